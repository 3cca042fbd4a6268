//! Zero-shot control with the pessimistic planner (max over actions of min over η) beside the
//! mean-model planner, and how well each predicts what its plans return on the true system.
//!
//! Per system: OpAX explores with the preset on the ensemble (zero-shot tasks after episode 0
//! and the last, on the mean model, as the explorer does); then, on the final model and its
//! calibration α, every zero-shot task is solved again with both planners, each with the
//! explorer's seed for the task. Per run it prints:
//! - the true return of the episode (`T` steps, or fewer when the balance task terminates);
//! - the **window** check: at every step `t` the planner's predicted value (the `H`-step
//!   return of its plan on the model: the mean one, or the pessimistic one) against the true
//!   reward the episode then collected over steps `t … t+H−1` (full windows only; a
//!   terminated episode's windows count nothing after its end). The executed actions after
//!   `t` are replanned, so this is the forecast of the closed loop;
//! - the **open-loop** check: each step's plan itself (its `H` actions) run on the true
//!   system from that step's state: the exact truth of the value predicted for that plan;
//! - how many of them fell below the prediction (a lower bound should have none), and the
//!   coverage of the model's calibrated interval `μ ± β α σ_ep` on the transitions the run
//!   visited (its own truth).
//!
//! `cargo run --release --example zero_shot_bounds [-- --seed N --systems pendulum,cartpole
//! --pendulum-episodes 8 --cartpole-episodes 10]` (the defaults; about 10 minutes on 2 cores,
//! 3 of them the pendulum's). Ends with `ok` when the claim holds: the mean planner's true
//! returns here equal, bit for bit, the explorer's own zero-shot returns after its last
//! episode (the same model, seeds and settings), and every run recorded one predicted value
//! and one plan per step; otherwise says what failed and exits with status 1.

// Only the verdict of the shared example code is used here.
#[allow(dead_code)]
mod common;

use std::time::Instant;

use clap::Parser;
use common::finish;
use rfx::core::accuracy::SetError;
use rfx::core::explore::{ZeroShotPlanner, solve_zero_shot, zero_shot_seed};
use rfx::core::model::{ModelKind, Prediction};
use rfx::core::plan::Strategy;
use rfx::core::value_check::ValueCheck;
use rfx::lab::preset::preset;
use rfx::lab::report::episode_line;
use rfx::sim::EnvKind;

#[derive(Parser)]
struct Args {
    /// The run's seed (exploration, evaluation sets and the zero-shot tasks' seeds).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The systems, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "pendulum,cartpole")]
    systems: Vec<EnvKind>,
    /// Exploration episodes on the pendulum (including the random episode 0).
    #[arg(long, default_value_t = 8)]
    pendulum_episodes: usize,
    /// Exploration episodes on the cart-pole.
    #[arg(long, default_value_t = 10)]
    cartpole_episodes: usize,
    /// Exploration episodes on the arm (`--systems arm`).
    #[arg(long, default_value_t = 10)]
    arm_episodes: usize,
}

/// One zero-shot run's measurements.
struct Row {
    system: EnvKind,
    task: String,
    planner: ZeroShotPlanner,
    steps: usize,
    value: f64,
    window: ValueCheck,
    open_loop: ValueCheck,
    coverage: f64,
    seconds: f64,
}

fn main() -> rfx::Result<()> {
    let args = Args::parse();
    let mut rows = Vec::new();
    let mut failed: Vec<String> = Vec::new();
    for &env in &args.systems {
        let episodes = match env {
            EnvKind::Pendulum => args.pendulum_episodes,
            EnvKind::CartPole => args.cartpole_episodes,
            EnvKind::Arm => args.arm_episodes,
        };
        let mut config = preset(
            env,
            Strategy::Opax,
            ModelKind::Ensemble,
            episodes,
            args.seed,
        );
        config.zero_shot_every = episodes.max(1);
        println!("== {env}: OpAX, {episodes} episodes, seed {}", args.seed);
        let run = rfx::lab::run(env, config.clone(), None, |m| {
            println!("{}", episode_line(m))
        })?;
        println!("explored in {:.1} s", run.seconds);
        let last = run
            .episodes
            .last()
            .ok_or_else(|| rfx::core::Error::invalid("episodes", 0, "at least 1 to fit a model"))?;
        let alpha = last.alpha.clone();
        println!("calibration alpha {alpha:.3?}");
        let model = run.model.as_model();
        let interval: Vec<f64> = alpha.iter().map(|a| config.mpc.beta * a).collect();
        let truths = env.zero_shot_systems();
        let zs = &config.zero_shot_mpc;
        for (k, truth) in truths.iter().enumerate() {
            for planner in ZeroShotPlanner::ALL {
                let mut z = env.zero_shot()?.swap_remove(k);
                let start = Instant::now();
                let r = solve_zero_shot(
                    model,
                    &mut z,
                    planner,
                    &alpha,
                    zs,
                    config.zero_shot_steps,
                    zero_shot_seed(config.seed, k),
                )?;
                let seconds = start.elapsed().as_secs_f64();
                let task = z.task.name().to_string();
                let steps = r.rewards.len();
                let ds = z.system.observation_dim();
                let width = ds + z.system.action_dim();
                if r.predicted.len() != steps || r.plans.len() != steps * r.horizon {
                    failed.push(format!(
                        "{env} {task} {planner}: not one value and plan per step"
                    ));
                }
                if planner == ZeroShotPlanner::Mean {
                    let own = last.zero_shot_return(&task);
                    if own.map(f64::to_bits) != Some(r.value.to_bits()) {
                        failed.push(format!(
                            "{env} {task}: mean planner {} but the explorer's {own:?}",
                            r.value
                        ));
                    }
                }
                let starts: Vec<f64> = r
                    .inputs
                    .chunks_exact(width)
                    .flat_map(|row| &row[..ds])
                    .copied()
                    .collect();
                let open =
                    truth.open_loop_returns(z.task.as_ref(), &starts, &r.plans, r.horizon)?;
                let mut p = Prediction::default();
                model.predict_into(&r.inputs, &mut p)?;
                let coverage = SetError::measure(&task, &p, &r.targets, &interval)?.coverage_joint;
                let row = Row {
                    system: env,
                    task,
                    planner,
                    steps,
                    value: r.value,
                    window: r.window_check()?,
                    open_loop: ValueCheck::compare(&r.predicted, &open)?,
                    coverage,
                    seconds,
                };
                println!("{}", line(&row, r.horizon));
                rows.push((row, r.horizon));
            }
        }
    }
    println!();
    println!(
        "| system | task | planner | H | steps | true return | windows | predicted | true | below \
         | open-loop predicted | open-loop true | open-loop below | cov (visited) | s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (row, h) in &rows {
        println!("{}", line(row, *h));
    }
    let failed: Vec<&str> = failed.iter().map(String::as_str).collect();
    let details = format!(
        "{} runs, seed {}; windows below their prediction: {}",
        rows.len(),
        args.seed,
        rows.iter()
            .map(|(r, _)| format!(
                "{} {} {} {}/{}",
                r.system, r.task, r.planner, r.window.below, r.window.windows
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    finish("zero_shot_bounds", &failed, &details);
    Ok(())
}

/// A markdown table row.
fn line(r: &Row, horizon: usize) -> String {
    let fraction = |c: &ValueCheck| {
        c.fraction_below().map_or("—".to_string(), |f| {
            format!("{}/{} ({:.0} %)", c.below, c.windows, 100.0 * f)
        })
    };
    format!(
        "| {} | {} | {} | {horizon} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.0} |",
        r.system,
        r.task,
        r.planner,
        r.steps,
        number(r.value),
        r.window.windows,
        number(r.window.mean_predicted),
        number(r.window.mean_true),
        fraction(&r.window),
        number(r.open_loop.mean_predicted),
        number(r.open_loop.mean_true),
        fraction(&r.open_loop),
        r.coverage,
        r.seconds
    )
}

/// Two decimals, or three significant digits for the keep-down task's returns near 0.
fn number(v: f64) -> String {
    if v != 0.0 && v.abs() < 0.1 {
        format!("{v:.2e}")
    } else {
        format!("{v:.2}")
    }
}
