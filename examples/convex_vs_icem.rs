//! Constrained control on a learned model: convex MPC (clarabel) against iCEM.
//!
//! ```sh
//! cargo run --release --example convex_vs_icem
//! ```
//!
//! One sparse GP per system is fitted on uniform one-step transitions; then both controllers
//! run the true system for 200 steps from a tilted start on the same model:
//! - pendulum stabilisation: from θ = 0.3 rad, speed limit |θ̇| ≤ 0.25 rad/s;
//! - cart-pole balance: from θ = 0.15 rad, cart limit |x| ≤ 0.3 m.
//!
//! iCEM maximises the task's reward (it has no notion of constraints); convex MPC tracks the
//! upright state under the constraints. Printed per controller: the task return, the steps
//! that broke the constraint on the true system, and the time per control step.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx::core::model::{Model, Samples, SparseGaussianProcess, SparseGpConfig};
use rfx::core::plan::{
    ConvexMpc, ConvexMpcConfig, IcemConfig, Mpc, MpcConfig, Objective, StateConstraint, Strategy,
    Tracking,
};
use rfx::core::{Bounds, Dataset, System, Task};
use rfx::sim::{
    CartPole, CartPoleBalance, CartPoleConfig, Pendulum, PendulumConfig, PendulumSwingUp,
};

const STEPS: usize = 200;

struct Outcome {
    ret: f64,
    violations: usize,
    ms_per_step: f64,
    steps: usize,
}

fn fit(data: &Dataset, inducing_points: usize) -> rfx::Result<SparseGaussianProcess> {
    let mut model = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points,
        ..Default::default()
    })?;
    model.fit(Samples::from_dataset(data)?)?;
    Ok(model)
}

/// Runs `control` on `system` from its current state.
fn run(
    system: &mut dyn System,
    start: Vec<f64>,
    task: &dyn Task,
    constraints: &[StateConstraint],
    mut control: impl FnMut(&[f64]) -> rfx::Result<Vec<f64>>,
) -> rfx::Result<Outcome> {
    let mut obs = start;
    let (mut ret, mut violations, mut seconds, mut steps) = (0.0, 0, 0.0, 0);
    for _ in 0..STEPS {
        let t = Instant::now();
        let action = control(&obs)?;
        seconds += t.elapsed().as_secs_f64();
        ret += task.reward(&obs, &action)?;
        let next = system.step(&action)?;
        steps += 1;
        if constraints
            .iter()
            .any(|c| c.violation(&next.observation) > 0.0)
        {
            violations += 1;
        }
        obs = next.observation;
        if next.terminated {
            break;
        }
    }
    Ok(Outcome {
        ret,
        violations,
        ms_per_step: 1e3 * seconds / steps.max(1) as f64,
        steps,
    })
}

fn icem(horizon: usize, obs_dim: usize) -> rfx::Result<Mpc> {
    let config = MpcConfig {
        icem: IcemConfig {
            horizon,
            population: 200,
            elites: 20,
            iterations: 4,
            ..Default::default()
        },
        ..Default::default()
    };
    Ok(Mpc::new(
        Strategy::Mean,
        config,
        obs_dim,
        Bounds::symmetric_unit(1),
        0,
    )?)
}

fn print(system: &str, name: &str, o: &Outcome) {
    println!(
        "{system:<10} {name:<11} return {:>8.2}  steps {:>3}  violations {:>3}  {:>7.2} ms/step",
        o.ret, o.steps, o.violations, o.ms_per_step
    );
}

/// Runs iCEM (on the task's reward) and then convex MPC (tracking under `constraints`) from
/// the same start, on the same model; the constraint is `|s[index]| <= limit`.
#[allow(clippy::too_many_arguments)] // one experiment's settings
fn compare<S: System>(
    sim: &mut S,
    start: impl Fn(&mut S) -> rfx::Result<Vec<f64>>,
    model: &dyn Model,
    task: &dyn Task,
    (index, limit): (usize, f64),
    icem_horizon: usize,
    convex: ConvexMpcConfig,
    tracking: Tracking,
) -> rfx::Result<(Outcome, Outcome)> {
    let ds = tracking.target().len();
    let constraints = [
        StateConstraint::upper(ds, index, limit),
        StateConstraint::lower(ds, index, -limit),
    ];
    let mut planner = icem(icem_horizon, ds)?;
    let scale = vec![1.0; ds];
    let s0 = start(sim)?;
    let sampled = run(sim, s0, task, &constraints, |obs| {
        Ok(planner
            .act(model, &scale, obs, Objective::Task(task))?
            .action)
    })?;
    let mut convex = ConvexMpc::new(convex)?;
    let bounds = Bounds::symmetric_unit(1);
    let s0 = start(sim)?;
    let planned = run(sim, s0, task, &constraints, |obs| {
        Ok(convex
            .plan(model, obs, &tracking, &constraints, &bounds)?
            .action)
    })?;
    Ok((sampled, planned))
}

fn pendulum() -> rfx::Result<(Outcome, Outcome)> {
    let mut sim = Pendulum::new(PendulumConfig::default())?;
    let mut rng = StdRng::seed_from_u64(1);
    let mut data = Dataset::new(3, 1)?;
    sim.reset(0)?;
    for _ in 0..1500 {
        let theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let speed = rng.random_range(-8.0..8.0);
        let u: f64 = rng.random_range(-1.0..1.0);
        sim.set_state(theta, speed)?;
        let next = sim.step(&[u])?;
        data.push(&[theta.cos(), theta.sin(), speed], &[u], &next.observation)?;
    }
    let model = fit(&data, 200)?;
    compare(
        &mut sim,
        |sim: &mut Pendulum| {
            sim.reset(0)?;
            sim.set_state(0.3, 0.0)?;
            Ok(vec![0.3f64.cos(), 0.3f64.sin(), 0.0])
        },
        &model,
        &PendulumSwingUp::default(),
        (2, 0.25),
        20,
        ConvexMpcConfig::default(),
        Tracking::new(vec![1.0, 0.0, 0.0], vec![1.0, 1.0, 0.1], vec![0.01])?,
    )
}

fn cartpole() -> rfx::Result<(Outcome, Outcome)> {
    let config = CartPoleConfig::balance();
    let mut sim = CartPole::new(config)?;
    let mut rng = StdRng::seed_from_u64(2);
    let mut data = Dataset::new(5, 1)?;
    sim.reset(0)?;
    for _ in 0..2000 {
        let s = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-0.6..0.6),
            rng.random_range(-2.0..2.0),
        ];
        let u: f64 = rng.random_range(-1.0..1.0);
        sim.reset(0)?;
        sim.set_state(s)?;
        let obs = [s[0], s[1], s[2].cos(), s[2].sin(), s[3]];
        let next = sim.step(&[u])?;
        data.push(&obs, &[u], &next.observation)?;
    }
    let model = fit(&data, 300)?;
    compare(
        &mut sim,
        |sim: &mut CartPole| {
            sim.reset(0)?;
            sim.set_state([0.0, 0.0, 0.15, 0.0])?;
            Ok(vec![0.0, 0.0, 0.15f64.cos(), 0.15f64.sin(), 0.0])
        },
        &model,
        &CartPoleBalance::default(),
        (0, 0.3),
        50,
        ConvexMpcConfig {
            horizon: 30,
            ..Default::default()
        },
        Tracking::new(
            vec![0.0, 0.0, 1.0, 0.0, 0.0],
            vec![1.0, 0.1, 10.0, 10.0, 0.1],
            vec![0.01],
        )?,
    )
}

fn main() -> rfx::Result<()> {
    let (p_icem, p_convex) = pendulum()?;
    print("pendulum", "icem", &p_icem);
    print("pendulum", "convex-mpc", &p_convex);
    let (c_icem, c_convex) = cartpole()?;
    print("cartpole", "icem", &c_icem);
    print("cartpole", "convex-mpc", &c_convex);
    println!(
        "convex_vs_icem: violations pendulum icem={} convex={}, cartpole icem={} convex={}",
        p_icem.violations, p_convex.violations, c_icem.violations, c_convex.violations
    );
    Ok(())
}
