//! The main job: explore the built-in pendulum with OpAX and with random actions on a
//! probabilistic ensemble, and show the epistemic uncertainty falling faster under OpAX.
//!
//! `cargo run --release --example pendulum_opax [-- EPISODES [SEED]]` (default 8 episodes,
//! seed 0; about two to three minutes on 2 cores). Writes `pendulum_opax.csv` with the
//! per-episode metrics of both runs. Ends with `ok` only when OpAX leaves less uncertainty,
//! a model closer to the truth (mean error on the reference set) and a better zero-shot
//! swing-up than random; otherwise says which failed and exits with status 1.

use rfx::core::model::ModelKind;
use rfx::core::plan::Strategy;
use rfx::lab::output::OutputFile;
use rfx::lab::preset::preset;
use rfx::lab::report::{episode_line, write};
use rfx::lab::{LogTarget, RunResult, run};
use rfx::sim::EnvKind;

fn main() -> rfx::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let episodes: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(8);
    let seed: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    let out = OutputFile::new("metrics file", std::path::Path::new("pendulum_opax.csv"))?;
    let mut results: Vec<RunResult> = Vec::new();
    for strategy in [Strategy::Opax, Strategy::Random] {
        let mut config = preset(
            EnvKind::Pendulum,
            strategy,
            ModelKind::Ensemble,
            episodes,
            seed,
        );
        config.zero_shot_every = episodes.div_ceil(2).max(1);
        println!("== {strategy}");
        let r = run(
            EnvKind::Pendulum,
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
    let last_max = |r: &RunResult| {
        r.episodes
            .last()
            .and_then(|m| m.uncertainty.first())
            .map_or(f64::NAN, |u| u.1)
    };
    let swing = |r: &RunResult| {
        r.episodes
            .last()
            .and_then(|m| m.zero_shot.first())
            .map_or(f64::NAN, |z| z.1)
    };
    // σ is the model's own belief; the error is measured against the simulator.
    let last_error = |r: &RunResult| {
        r.episodes
            .last()
            .and_then(|m| m.model_error.iter().find(|e| e.set == "reference"))
            .map_or(f64::NAN, |e| e.mean)
    };
    let (opax, random) = (&results[0], &results[1]);
    // NaN (a metric missing) is never below anything: the claim then fails.
    let below = |a: f64, b: f64| a.partial_cmp(&b) == Some(std::cmp::Ordering::Less);
    let mut failed = Vec::new();
    if !below(last_max(opax), last_max(random)) {
        failed.push("OpAX did not leave less uncertainty than random");
    }
    if !below(last_error(opax), last_error(random)) {
        failed.push("OpAX's model is not closer to the truth than random's");
    }
    if !below(swing(random), swing(opax)) {
        failed.push("OpAX's model did not swing up better than random's");
    }
    let verdict = if failed.is_empty() {
        "ok".to_string()
    } else {
        format!("NOT ok ({})", failed.join("; "))
    };
    println!(
        "pendulum_opax: {verdict}, max sigma opax={:.4} random={:.4}, error opax={:.4} \
         random={:.4}, swing-up opax={:.1} random={:.1}",
        last_max(opax),
        last_max(random),
        last_error(opax),
        last_error(random),
        swing(opax),
        swing(random)
    );
    if !failed.is_empty() {
        std::process::exit(1);
    }
    Ok(())
}
