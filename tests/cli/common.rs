//! Helpers shared by the CLI tests: running the `rfx` binary, temporary directories, tiny
//! configuration files, and matchers of run-log errors and metrics.

use std::path::{Path, PathBuf};
use std::process::Command;

use rfx::core::explore::EpisodeMetrics;
use rfx::core::{Error, LogProblem};

/// Runs the `rfx` binary cargo built for these tests with `args`.
pub fn rfx(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rfx"))
        .args(args)
        .output()
        .expect("run rfx")
}

/// The directory `rfx-cli-{name}-{pid}` in the system's temporary directory, created if
/// missing (whatever a previous run left in it stays).
pub fn cli_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rfx-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An empty directory `rfx-log-{name}-{pid}` in the system's temporary directory (removed
/// first if a previous run left it).
pub fn log_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rfx-log-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes `dir/tiny.toml`: 2 episodes of 20 steps, no zero-shot evaluation, a small ensemble
/// and planner.
pub fn tiny_config(dir: &Path) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        "episodes = 2\nsteps = 20\nzero_shot_every = 0\n[model.ensemble]\nhidden = [8]\nepochs = 3\n\
         [mpc.icem]\nhorizon = 5\npopulation = 20\nelites = 4\niterations = 2\n",
    )
    .unwrap();
    path
}

/// Tiny exploration settings as a file, without `episodes`: 25 steps, a zero-shot evaluation
/// every second episode, a small ensemble and small planners.
pub const TINY: &str = "steps = 25\nzero_shot_every = 2\nzero_shot_steps = 20\n\
    [model.ensemble]\nhidden = [16]\nepochs = 3\n\
    [mpc.icem]\nhorizon = 5\npopulation = 20\nelites = 4\niterations = 2\n\
    [zero_shot_mpc.icem]\nhorizon = 5\npopulation = 20\nelites = 4\niterations = 2\n";

/// The problem of a run-log error; panics on any other error.
pub fn log_error(e: Error) -> LogProblem {
    match e {
        Error::Log { problem, .. } => problem,
        other => panic!("expected a log error, got {other}"),
    }
}

/// Metrics without their wall-clock timings, which differ between runs.
pub fn untimed(m: &[EpisodeMetrics]) -> Vec<EpisodeMetrics> {
    m.iter()
        .map(|e| EpisodeMetrics {
            plan_seconds: 0.0,
            fit_seconds: 0.0,
            zero_shot_seconds: 0.0,
            evaluation_seconds: 0.0,
            event_seconds: 0.0,
            seconds: 0.0,
            ..e.clone()
        })
        .collect()
}

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}
