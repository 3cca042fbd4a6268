//! Helpers shared by the rfx-lab integration tests: a fresh temporary directory, a tiny
//! exploration preset, matchers of typed errors, the shipped example configurations and a
//! fixed-size thread pool.

use std::path::{Path, PathBuf};

use rfx_core::explore::ExplorerConfig;
use rfx_core::model::ModelKind;
use rfx_core::plan::{IcemConfig, Strategy};
use rfx_core::{Error, LogProblem};
use rfx_sim::{EnvKind, Error as SimError};

/// An empty directory `rfx-log-{name}-{pid}` in the system's temporary directory (removed
/// first if a previous run left it).
pub fn log_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rfx-log-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The pendulum OpAX preset (seed 4) shrunk to seconds: 25 steps per episode, a zero-shot
/// evaluation every second episode, a small ensemble and planner.
pub fn tiny(episodes: usize) -> ExplorerConfig {
    let mut c = rfx_lab::preset::Preset::Fast.config(
        EnvKind::Pendulum,
        Strategy::Opax,
        ModelKind::Ensemble,
        episodes,
        4,
    );
    c.steps = 25;
    c.zero_shot_every = 2;
    c.zero_shot_steps = 20;
    c.model.ensemble.hidden = vec![16];
    c.model.ensemble.epochs = 3;
    let small = IcemConfig {
        horizon: 5,
        population: 20,
        elites: 4,
        iterations: 2,
        ..Default::default()
    };
    c.mpc.icem = small.clone();
    c.zero_shot_mpc.icem = small;
    c
}

/// The problem of a run-log error; panics on any other error.
pub fn log_error(e: Error) -> LogProblem {
    match e {
        Error::Log { problem, .. } => problem,
        other => panic!("expected a log error, got {other}"),
    }
}

/// The problem of a run-log error wrapped in the application layer's error.
pub fn rfx_error(e: rfx_lab::Error) -> LogProblem {
    match e {
        rfx_lab::Error::Core(e) => log_error(e),
        other => panic!("expected a core log error, got {other}"),
    }
}

/// The name of an invalid simulator parameter; panics on any other error.
pub fn invalid_name(e: SimError) -> String {
    match e {
        SimError::InvalidParameter { name, .. } => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

/// The shipped example configurations, `examples/configs` of the workspace root.
pub fn example_configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/configs")
}

/// Runs `f` in a fresh rayon pool of `threads` threads.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Property-test settings of `cases` cases from a fixed seed, so that CI runs the same cases
/// every time (a failure reproduces); `PROPTEST_RNG_SEED=N` explores other ones.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed_1700);
    proptest::test_runner::Config {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..proptest::test_runner::Config::default()
    }
}
