//! What the exploration examples share: one preset run per strategy, the last episode's
//! metrics, and a verdict that says `ok` only when every claim held.

use rfx::core::explore::EpisodeMetrics;
use rfx::core::model::ModelKind;
use rfx::core::plan::Strategy;
use rfx::lab::output::OutputFile;
use rfx::lab::preset::preset;
use rfx::lab::report::{episode_line, write};
use rfx::lab::{LogTarget, RunResult, run};
use rfx::sim::EnvKind;

/// `[-- EPISODES [SEED]]` from the command line, with the example's default episodes.
pub fn episodes_and_seed(default_episodes: usize) -> (usize, u64) {
    let args: Vec<String> = std::env::args().collect();
    let episodes = args
        .get(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default_episodes);
    let seed = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    (episodes, seed)
}

/// Explores `env` with each strategy on the preset's ensemble, zero-shot tasks halfway and
/// at the end, a dated log per run under `runs/`, and every run's metrics written to `csv`
/// (checked before the first step).
pub fn explore_each(
    env: EnvKind,
    strategies: &[Strategy],
    episodes: usize,
    seed: u64,
    csv: &str,
) -> rfx::Result<Vec<RunResult>> {
    let out = OutputFile::new("metrics file", std::path::Path::new(csv))?;
    let mut results = Vec::new();
    for &strategy in strategies {
        let mut config = preset(env, strategy, ModelKind::Ensemble, episodes, seed);
        config.zero_shot_every = episodes.div_ceil(2).max(1);
        println!("== {strategy}");
        let r = run(env, config, Some(&LogTarget::dated("runs")), |m| {
            println!("{}", episode_line(m))
        })?;
        if let Some(log) = &r.log {
            println!("{strategy}: {:.1} s, log {}", r.seconds, log.display());
        }
        results.push(r);
    }
    write(&out, &results)?;
    Ok(results)
}

/// A metric of the run's last episode; NaN when it is missing, which no comparison passes.
pub fn last(r: &RunResult, metric: impl Fn(&EpisodeMetrics) -> Option<f64>) -> f64 {
    r.episodes.last().and_then(metric).unwrap_or(f64::NAN)
}

/// `a < b`, false when either is NaN.
pub fn below(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Less)
}

/// Prints `NAME: ok, DETAILS` when nothing failed, else `NAME: NOT ok (what failed), DETAILS`
/// and exits with status 1.
pub fn finish(name: &str, failed: &[&str], details: &str) {
    if failed.is_empty() {
        println!("{name}: ok, {details}");
    } else {
        println!("{name}: NOT ok ({}), {details}", failed.join("; "));
        std::process::exit(1);
    }
}
