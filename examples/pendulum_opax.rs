//! The main job: explore the built-in pendulum with OpAX and with random actions on a
//! probabilistic ensemble, and show the epistemic uncertainty falling faster under OpAX.
//!
//! `cargo run --release --example pendulum_opax [-- EPISODES [SEED]]` (default 8 episodes,
//! seed 0; about 75 s on 2 cores). Writes `pendulum_opax.csv` with the
//! per-episode metrics of both runs. Ends with `ok` only when OpAX leaves less uncertainty,
//! a model closer to the truth (mean error on the reference set) and a better zero-shot
//! swing-up than random; otherwise says which failed and exits with status 1.

mod common;

use common::{below, episodes_and_seed, explore_each, finish, last};
use rfx::core::plan::Strategy;
use rfx::sim::EnvKind;

fn main() -> rfx::Result<()> {
    let (episodes, seed) = episodes_and_seed(8);
    let results = explore_each(
        EnvKind::Pendulum,
        &[Strategy::Opax, Strategy::Random],
        episodes,
        seed,
        "pendulum_opax.csv",
    )?;
    let (opax, random) = (&results[0], &results[1]);
    // σ is the model's own belief; the error is measured against the simulator.
    let sigma = |r| last(r, |m| m.max_sigma("reference"));
    let error = |r| last(r, |m| m.mean_error("reference"));
    let swing = |r| last(r, |m| m.zero_shot_return("swing-up"));
    let mut failed = Vec::new();
    if !below(sigma(opax), sigma(random)) {
        failed.push("OpAX did not leave less uncertainty than random");
    }
    if !below(error(opax), error(random)) {
        failed.push("OpAX's model is not closer to the truth than random's");
    }
    if !below(swing(random), swing(opax)) {
        failed.push("OpAX's model did not swing up better than random's");
    }
    let details = format!(
        "max sigma opax={:.4} random={:.4}, error opax={:.4} random={:.4}, swing-up opax={:.1} \
         random={:.1}",
        sigma(opax),
        sigma(random),
        error(opax),
        error(random),
        swing(opax),
        swing(random)
    );
    finish("pendulum_opax", &failed, &details);
    Ok(())
}
