//! RH-UCRL against its ablations on the pendulum swing-up, with a learned model of the
//! disturbance.
//!
//! Per seed: OpAX explores `JointInputs` (the pendulum, with a disturbance torque of up to
//! `BOUND` N·m as an extra action entry) on a probabilistic ensemble. Then each controller
//! (`rh-ucrl`, `h-ucrl`, `maximin`, `best-response`, `domain-randomization`, `epopt`, as
//! `RobustMpc`) swings the true pendulum up for 200 steps:
//! - at masses ×0.1…×2 without a disturbance (parameter robustness);
//! - at the nominal mass against fixed adversaries: none, constant ±1, and one opposing the
//!   swing (`d = −sign θ̇`); the worst of the three adversaries is the worst-case return.
//!
//! `cargo run --release --example rhucrl_pendulum [-- SEEDS [EPISODES [FIRST_SEED]]]` (default
//! 3 seeds from 0, 10 episodes). Writes `rhucrl_pendulum.csv`; `python -m rfx.plot
//! rhucrl_pendulum.csv` draws the mass sweep.

use rfx::core::explore::Explorer;
use rfx::core::model::ModelKind;
use rfx::core::plan::{IcemConfig, MpcConfig, RobustMpc, RobustStrategy, Strategy};
use rfx::core::{Bounds, Disturbable, JointInputs, Model, System};
use rfx::sim::{EnvKind, Pendulum, PendulumConfig, PendulumSwingUp};

const BOUND: f64 = 0.5;
const STEPS: usize = 200;
const MASSES: [f64; 7] = [0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0];

/// The adversaries of the worst case.
#[derive(Clone, Copy)]
enum Adversary {
    None,
    Constant(f64),
    AgainstSwing,
}

impl Adversary {
    fn name(self) -> String {
        match self {
            Adversary::None => "none".into(),
            Adversary::Constant(c) => format!("constant {c:+}"),
            Adversary::AgainstSwing => "against the swing".into(),
        }
    }

    fn push(self, obs: &[f64]) -> f64 {
        match self {
            Adversary::None => 0.0,
            Adversary::Constant(c) => c,
            Adversary::AgainstSwing => -obs[2].signum(),
        }
    }
}

fn pendulum(mass: f64) -> rfx::Result<Pendulum> {
    let mut c = PendulumConfig {
        disturbance_bound: BOUND,
        ..Default::default()
    };
    c.params.mass *= mass;
    Ok(Pendulum::new(c)?)
}

fn controller(strategy: RobustStrategy, seed: u64) -> rfx::Result<RobustMpc> {
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 20,
            population: 60,
            elites: 6,
            iterations: 3,
            ..Default::default()
        },
        ..Default::default()
    };
    Ok(RobustMpc::new(
        strategy,
        config,
        3,
        Bounds::symmetric_unit(1),
        1,
        1,
        seed,
    )?)
}

/// The swing-up return of `strategy` on the pendulum at `mass` × nominal against `adversary`.
fn episode(
    model: &dyn Model,
    alpha: &[f64],
    strategy: RobustStrategy,
    mass: f64,
    adversary: Adversary,
    seed: u64,
) -> rfx::Result<f64> {
    let mut system = pendulum(mass)?;
    let task = PendulumSwingUp::default();
    let mut mpc = controller(strategy, seed)?;
    let mut obs = system.reset(seed)?;
    let mut total = 0.0;
    for _ in 0..STEPS {
        let d = mpc.act(model, alpha, &obs, &task)?;
        total += rfx::core::Task::reward(&task, &obs, &d.action)?;
        obs = system
            .step_disturbed(&d.action, &[adversary.push(&obs)])?
            .observation;
    }
    Ok(total)
}

/// Positional argument `i`, or `default` when it is absent; a malformed one is an error.
fn arg<T: std::str::FromStr>(args: &[String], i: usize, name: &str, default: T) -> rfx::Result<T> {
    match args.get(i) {
        None => Ok(default),
        Some(a) => a.parse().map_err(|_| {
            rfx::Error::Config(format!("{name} = '{a}': expected a non-negative integer"))
        }),
    }
}

fn main() -> rfx::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = arg(&args, 1, "SEEDS", 3)?;
    let episodes: usize = arg(&args, 2, "EPISODES", 10)?;
    let first: u64 = arg(&args, 3, "FIRST_SEED", 0)?;
    let mut csv = String::from("seed,strategy,mass,adversary,return\n");
    let adversaries = [
        Adversary::None,
        Adversary::Constant(1.0),
        Adversary::Constant(-1.0),
        Adversary::AgainstSwing,
    ];
    for seed in first..first.saturating_add(seeds) {
        let start = std::time::Instant::now();
        let joint = JointInputs::new(Box::new(pendulum(1.0)?) as Box<dyn Disturbable>)?;
        let mut config = rfx::lab::preset::preset(
            EnvKind::Pendulum,
            Strategy::Opax,
            ModelKind::Ensemble,
            episodes,
            seed,
        );
        config.zero_shot_every = 0;
        let mut explorer = Explorer::new(config, Box::new(joint), vec![], vec![])?;
        explorer.run(|_| Ok(()))?;
        let alpha = explorer.alpha().to_vec();
        let model = explorer.into_model();
        println!(
            "seed {seed}: explored {episodes} episodes in {:.0} s",
            start.elapsed().as_secs_f64()
        );
        for strategy in RobustStrategy::ALL {
            let mut line = format!("seed {seed} {:<20}", strategy.to_string());
            for mass in MASSES {
                let r = episode(
                    model.as_ref(),
                    &alpha,
                    strategy,
                    mass,
                    Adversary::None,
                    seed,
                )?;
                line.push_str(&format!(" m×{mass} {r:7.1}"));
                csv.push_str(&format!("{seed},{strategy},{mass},none,{r}\n"));
            }
            let mut worst = f64::INFINITY;
            for adversary in &adversaries[1..] {
                let r = episode(model.as_ref(), &alpha, strategy, 1.0, *adversary, seed)?;
                worst = worst.min(r);
                csv.push_str(&format!("{seed},{strategy},1,{},{r}\n", adversary.name()));
            }
            line.push_str(&format!("  worst case {worst:7.1}"));
            println!("{line}");
            std::fs::write("rhucrl_pendulum.csv", &csv)?;
        }
    }
    println!("rhucrl_pendulum: results in rhucrl_pendulum.csv");
    Ok(())
}
