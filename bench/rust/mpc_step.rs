//! Times one exploration MPC step (iCEM through a probabilistic ensemble) and prints one JSON
//! object, for `bench/mpc_step_vs_torch.py`.
//!
//! ```sh
//! cargo run --release --example mpc_step -- --population 500 --elites 50 --iterations 5 \
//!     --horizon 20 --members 5 --hidden 200,200,200 --decay 1
//! ```
//!
//! The ensemble (pendulum-sized: 3 observations + 1 action in, 3 outputs) is fitted for one
//! epoch on synthetic transitions: the time of a step does not depend on the weights. The
//! step is `Mpc::act` with the information-gain objective from a fixed observation; its
//! warm start shifts between steps as in a real run. The timing is the median over
//! `--repeats` steps after one warm-up step. Also printed: the step's forward-pass FLOPs
//! (every candidate, particle, time step and member through the network) and faer's f32 GEMM
//! rate on one hidden layer of one prediction chunk (256 rows), the roofline of
//! BENCHMARKS.md.
//!
//! With `--dump DIR` it also writes the fitted ensemble (`DIR/model.json`, its serde form) and
//! `DIR/check.json`: 64 seeded candidate sequences and the scores the planner's own rollout
//! gives them (`Mpc::evaluate`), so that `bench/mpc_step_jax.py` can check that its objective
//! is rfx's on the same inputs.

mod timing;

use clap::Parser;
use rfx::core::model::Bootstrap;
use rfx::core::plan::{IcemConfig, Mpc, MpcConfig, Objective, Strategy};
use rfx::core::{Bounds, Ensemble, EnsembleConfig, Model, Samples};

#[derive(Parser)]
struct Args {
    /// opax, orx, mean or pets.
    #[arg(long, default_value = "opax")]
    strategy: Strategy,
    #[arg(long, default_value_t = 500)]
    population: usize,
    #[arg(long, default_value_t = 50)]
    elites: usize,
    #[arg(long, default_value_t = 5)]
    iterations: usize,
    #[arg(long, default_value_t = 20)]
    horizon: usize,
    /// iCEM's population decay per iteration (1: the same population every iteration).
    #[arg(long, default_value_t = 1.0)]
    decay: f64,
    /// Rollouts per candidate, with aleatoric sampling when more than one.
    #[arg(long, default_value_t = 1)]
    particles: usize,
    #[arg(long, default_value_t = 5)]
    members: usize,
    #[arg(long, default_value = "200,200,200", value_delimiter = ',')]
    hidden: Vec<usize>,
    #[arg(long, default_value_t = 7)]
    repeats: usize,
    /// Write the model, candidates and their scores here (see the module docs).
    #[arg(long)]
    dump: Option<std::path::PathBuf>,
}

const OBS: usize = 3;
const ACT: usize = 1;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let rows = 1000;
    let x: Vec<f64> = (0..rows * (OBS + ACT))
        .map(|i| (i as f64 * 0.618).sin())
        .collect();
    let y: Vec<f64> = x
        .chunks(OBS + ACT)
        .flat_map(|r| (0..OBS).map(move |j| 0.1 * (r[j] + r[OBS]).sin()))
        .collect();
    let mut model = Ensemble::new(EnsembleConfig {
        members: args.members,
        hidden: args.hidden.clone(),
        epochs: 1,
        bootstrap: Bootstrap::None,
        ..EnsembleConfig::default()
    })?;
    model.fit(Samples::new(&x, &y, OBS + ACT, OBS)?)?;

    let config = MpcConfig {
        icem: IcemConfig {
            horizon: args.horizon,
            population: args.population,
            elites: args.elites,
            iterations: args.iterations,
            population_decay: args.decay,
            ..IcemConfig::default()
        },
        particles: args.particles,
        sample_aleatoric: args.particles > 1,
        ..MpcConfig::default()
    };
    let mut mpc = Mpc::new(args.strategy, config, OBS, Bounds::symmetric_unit(ACT), 0)?;
    let observation = [-1.0, 0.0, 0.0];
    let scale = [1.0; OBS];
    if let Some(dir) = &args.dump {
        dump(dir, &model, &mut mpc, &scale, &observation, args.horizon)?;
    }
    let mut evaluated = 0;
    let mut error = None;
    let median = timing::median_seconds(args.repeats, || {
        match mpc.act(&model, &scale, &observation, Objective::InformationGain) {
            Ok(d) => evaluated = d.evaluated,
            Err(e) => error = Some(e),
        }
    });
    if let Some(e) = error {
        return Err(e.into());
    }
    // Multiply-adds of one row through one member: inputs → hidden → … → mean and log-variance.
    let widths: Vec<usize> = std::iter::once(OBS + ACT)
        .chain(args.hidden.iter().copied())
        .chain(std::iter::once(2 * OBS))
        .collect();
    let macs: usize = widths.windows(2).map(|w| w[0] * w[1]).sum();
    let rows = evaluated * args.particles * args.horizon * args.members;
    let flops = 2.0 * (rows * macs) as f64;
    let hidden = args.hidden.first().copied().unwrap_or(1);
    let next = args.hidden.get(1).copied().unwrap_or(hidden);
    let (gemm_seq, gemm_par) = timing::gemm_gflops(256, hidden, next, 3);
    println!(
        "{{\"strategy\": \"{}\", \"threads\": {}, \"population\": {}, \"elites\": {}, \
         \"iterations\": {}, \"horizon\": {}, \"decay\": {}, \"particles\": {}, \
         \"members\": {}, \"hidden\": {:?}, \"candidates_evaluated\": {evaluated}, \
         \"step_s\": {median:.6}, \"forward_gflop\": {:.3}, \"gflops\": {:.2}, \
         \"gemm_seq_gflops\": {gemm_seq:.2}, \"gemm_parallel_gflops\": {gemm_par:.2}}}",
        args.strategy,
        rayon::current_num_threads(),
        args.population,
        args.elites,
        args.iterations,
        args.horizon,
        args.decay,
        args.particles,
        args.members,
        args.hidden,
        flops / 1e9,
        flops / median / 1e9,
    );
    Ok(())
}

/// The model and 64 candidates with rfx's scores, for an objective check elsewhere.
fn dump(
    dir: &std::path::Path,
    model: &Ensemble,
    mpc: &mut Mpc,
    scale: &[f64],
    observation: &[f64],
    horizon: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    use rand::{RngExt, SeedableRng};
    std::fs::create_dir_all(dir)?;
    let step = if mpc.strategy().optimises_eta() {
        ACT + OBS
    } else {
        ACT
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let candidates: Vec<f64> = (0..64 * horizon * step)
        .map(|_| rng.random_range(-1.0..=1.0))
        .collect();
    let scores = mpc.evaluate(
        model,
        scale,
        observation,
        &candidates,
        Objective::InformationGain,
    )?;
    std::fs::write(dir.join("model.json"), serde_json::to_string(model)?)?;
    let check = serde_json::json!({
        "strategy": mpc.strategy().to_string(),
        "observation": observation,
        "scale": scale,
        "beta": MpcConfig::default().beta,
        "noise_floor": MpcConfig::default().noise_floor,
        "horizon": horizon,
        "step": step,
        "candidates": candidates,
        "scores": scores,
    });
    std::fs::write(dir.join("check.json"), serde_json::to_string(&check)?)?;
    Ok(())
}
