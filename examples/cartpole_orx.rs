//! Explore the cart-pole (hanging start, clamped track) with ORX and with random actions on a
//! probabilistic ensemble, then plan its two tasks zero-shot on each model: balance from
//! upright (1 per step while the pole stays within 12° and the cart on the track, out of 200
//! steps) and the PETS swing-up from hanging (at most 1 per step, out of 200).
//!
//! `cargo run --release --example cartpole_orx [-- EPISODES [SEED]]` (default 6 episodes,
//! seed 0). Writes `cartpole_orx.csv` with the per-episode metrics of both runs. Ends with
//! `ok` only when ORX leaves less uncertainty (max Σσ_ep on the reference set) and a model
//! closer to the truth (mean error on the reference set) than random; otherwise says which
//! failed and exits with status 1. The zero-shot returns are reported, not claimed: the
//! example checks no threshold on them.

use rfx::core::model::ModelKind;
use rfx::core::plan::Strategy;
use rfx::lab::output::OutputFile;
use rfx::lab::preset::preset;
use rfx::lab::report::{episode_line, write};
use rfx::lab::{LogTarget, RunResult, run};
use rfx::sim::EnvKind;

fn main() -> rfx::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let episodes: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(6);
    let seed: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    let out = OutputFile::new("metrics file", std::path::Path::new("cartpole_orx.csv"))?;
    let mut results: Vec<RunResult> = Vec::new();
    for strategy in [Strategy::Orx, Strategy::Random] {
        let mut config = preset(
            EnvKind::CartPole,
            strategy,
            ModelKind::Ensemble,
            episodes,
            seed,
        );
        config.zero_shot_every = episodes.div_ceil(2).max(1);
        println!("== {strategy}");
        let r = run(
            EnvKind::CartPole,
            config,
            Some(&LogTarget::dated("runs")),
            |m| println!("{}", episode_line(m)),
        )?;
        if let Some(log) = &r.log {
            println!("{strategy}: {:.1} s, log {}", r.seconds, log.display());
        }
        results.push(r);
    }
    write(&out, &results)?;
    // The first evaluation set is the reference set.
    let last_max = |r: &RunResult| {
        r.episodes
            .last()
            .and_then(|m| m.uncertainty.first())
            .map_or(f64::NAN, |u| u.1)
    };
    // σ is the model's own belief; the error is measured against the simulator.
    let last_error = |r: &RunResult| {
        r.episodes
            .last()
            .and_then(|m| m.model_error.iter().find(|e| e.set == "reference"))
            .map_or(f64::NAN, |e| e.mean)
    };
    let task = |r: &RunResult, name: &str| {
        r.episodes
            .last()
            .and_then(|m| m.zero_shot.iter().find(|z| z.0 == name))
            .map_or(f64::NAN, |z| z.1)
    };
    let (orx, random) = (&results[0], &results[1]);
    // NaN (a metric missing) is never below anything: the claim then fails.
    let below = |a: f64, b: f64| a.partial_cmp(&b) == Some(std::cmp::Ordering::Less);
    let mut failed = Vec::new();
    if !below(last_max(orx), last_max(random)) {
        failed.push("ORX did not leave less uncertainty than random");
    }
    if !below(last_error(orx), last_error(random)) {
        failed.push("ORX's model is not closer to the truth than random's");
    }
    let verdict = if failed.is_empty() {
        "ok".to_string()
    } else {
        format!("NOT ok ({})", failed.join("; "))
    };
    println!(
        "cartpole_orx: {verdict}, max sigma orx={:.4} random={:.4}, error orx={:.4} \
         random={:.4}; zero-shot (reported, not checked) balance orx={:.1} random={:.1} \
         of 200, swing-up orx={:.1} random={:.1} of 200",
        last_max(orx),
        last_max(random),
        last_error(orx),
        last_error(random),
        task(orx, "balance"),
        task(random, "balance"),
        task(orx, "swing-up"),
        task(random, "swing-up"),
    );
    if !failed.is_empty() {
        std::process::exit(1);
    }
    Ok(())
}
