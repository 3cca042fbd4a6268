//! The main job: explore the built-in pendulum with OpAX and with random actions on a
//! probabilistic ensemble, and show the epistemic uncertainty and the model's true error
//! falling faster under OpAX.
//!
//! `cargo run --release --example pendulum_opax [-- EPISODES [SEED]]` (default 10 episodes,
//! seed 0; a few minutes on 2 cores). Writes `pendulum_opax.csv` with the per-episode
//! metrics of both runs. Ends with `ok` only when OpAX leaves less uncertainty, a model closer
//! to the truth (mean error on the reference set) and a better zero-shot swing-up than random;
//! otherwise says which failed and exits with status 1. The final line gives both ratios and
//! which run meets the paper's criterion (max σ ≤ 0.03 and mean error ≤ 0.005 on the reference
//! set, swing-up ≥ −380).

mod common;

use common::{below, episodes_and_seed, explore_each, finish, last};
use rfx::core::explore::EpisodeMetrics;
use rfx::core::plan::Strategy;
use rfx::sim::EnvKind;

/// The criterion the default preset is judged by, as the results pages state it.
const MAX_SIGMA: f64 = 0.03;
const MEAN_ERROR: f64 = 0.005;
const SWING_UP: f64 = -380.0;

fn main() -> rfx::Result<()> {
    let (episodes, seed) = episodes_and_seed(10);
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
    let meets = |r| last(r, meets_criterion) == 1.0;
    let criterion = match (meets(opax), meets(random)) {
        (true, false) => "OpAX meets the criterion, random does not",
        (true, true) => "both meet the criterion",
        (false, true) => "random meets the criterion, OpAX does not",
        (false, false) => "neither meets the criterion yet",
    };
    let details = format!(
        "after {episodes} episodes random leaves {}× OpAX's max sigma ({:.4} vs {:.4}) and \
         {}× its error ({:.4} vs {:.4}); swing-up opax={:.1} random={:.1}; {criterion}",
        ratio(sigma(random), sigma(opax)),
        sigma(random),
        sigma(opax),
        ratio(error(random), error(opax)),
        error(random),
        error(opax),
        swing(opax),
        swing(random)
    );
    finish("pendulum_opax", &failed, &details);
    Ok(())
}

/// `a / b` to one decimal below 10 and whole above (`1.2`, `54`).
fn ratio(a: f64, b: f64) -> String {
    let r = a / b;
    if r < 10.0 {
        format!("{r:.1}")
    } else {
        format!("{r:.0}")
    }
}

/// 1 when an episode meets the criterion on all three counts, 0 when it does not.
fn meets_criterion(m: &EpisodeMetrics) -> Option<f64> {
    let ok = m.max_sigma("reference")? <= MAX_SIGMA
        && m.mean_error("reference")? <= MEAN_ERROR
        && m.zero_shot_return("swing-up")? >= SWING_UP;
    Some(if ok { 1.0 } else { 0.0 })
}
