//! Explore the cart-pole (hanging start, clamped track) with ORX on a probabilistic ensemble,
//! then solve its tasks zero-shot: balance from upright and the PETS swing-up.
//!
//! `cargo run --release --example cartpole_orx [-- EPISODES [SEED]]` (default 6 episodes,
//! seed 0). Writes `cartpole_orx.csv`.

use rfx::core::model::ModelKind;
use rfx::core::plan::Strategy;
use rfx::lab::output::OutputFile;
use rfx::lab::preset::preset;
use rfx::lab::report::{episode_line, table, write};
use rfx::lab::{LogTarget, run};
use rfx::sim::EnvKind;

fn main() -> rfx::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let episodes: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(6);
    let seed: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    let out = OutputFile::new("metrics file", std::path::Path::new("cartpole_orx.csv"))?;
    let mut config = preset(
        EnvKind::CartPole,
        Strategy::Orx,
        ModelKind::Ensemble,
        episodes,
        seed,
    );
    config.zero_shot_every = episodes.div_ceil(2).max(1);
    let r = run(
        EnvKind::CartPole,
        config,
        Some(&LogTarget::dated("runs")),
        |m| println!("{}", episode_line(m)),
    )?;
    print!("{}", table(&r));
    if let Some(log) = &r.log {
        println!("log {}", log.display());
    }
    write(&out, std::slice::from_ref(&r))?;
    let last = r.episodes.last();
    let max = last
        .and_then(|m| m.uncertainty.first())
        .map_or(f64::NAN, |u| u.1);
    let z = |k: usize| {
        last.and_then(|m| m.zero_shot.get(k))
            .map_or(f64::NAN, |z| z.1)
    };
    println!(
        "cartpole_orx: ok, max sigma {max:.4}, balance {:.1}, swing-up {:.1}, {:.1} s",
        z(0),
        z(1),
        r.seconds
    );
    Ok(())
}
