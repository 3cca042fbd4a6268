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

mod common;

use common::{below, episodes_and_seed, explore_each, finish, last};
use rfx::core::plan::Strategy;
use rfx::sim::EnvKind;

fn main() -> rfx::Result<()> {
    let (episodes, seed) = episodes_and_seed(6);
    let results = explore_each(
        EnvKind::CartPole,
        &[Strategy::Orx, Strategy::Random],
        episodes,
        seed,
        "cartpole_orx.csv",
    )?;
    let (orx, random) = (&results[0], &results[1]);
    // σ is the model's own belief; the error is measured against the simulator.
    let sigma = |r| last(r, |m| m.max_sigma("reference"));
    let error = |r| last(r, |m| m.mean_error("reference"));
    let task = |r, name: &str| last(r, |m| m.zero_shot_return(name));
    let mut failed = Vec::new();
    if !below(sigma(orx), sigma(random)) {
        failed.push("ORX did not leave less uncertainty than random");
    }
    if !below(error(orx), error(random)) {
        failed.push("ORX's model is not closer to the truth than random's");
    }
    let details = format!(
        "max sigma orx={:.4} random={:.4}, error orx={:.4} random={:.4}; zero-shot (reported, \
         not checked) balance orx={:.1} random={:.1} of 200, swing-up orx={:.1} random={:.1} \
         of 200",
        sigma(orx),
        sigma(random),
        error(orx),
        error(random),
        task(orx, "balance"),
        task(random, "balance"),
        task(orx, "swing-up"),
        task(random, "swing-up"),
    );
    finish("cartpole_orx", &failed, &details);
    Ok(())
}
