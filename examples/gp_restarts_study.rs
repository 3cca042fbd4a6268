//! Why an exploring GP needs restarts: explore the pendulum with the preset's exact GP, then
//! refit the data of the first k episodes offline from several single starts (the previous
//! k's best, and fixed starts at lengthscale = variance = 1, 10, 100, and lengthscale 3) and
//! print each start's negative log marginal likelihood, hyperparameters and mean error
//! against the true transitions of the reference set (docs/results/exploration.md, "GP
//! hyperparameters during exploration").
//!
//! ```sh
//! cargo run --release --example gp_restarts_study -- opax 0 3   # STRATEGY SEED EPISODES
//! ```
use rfx_core::explore::Explorer;
use rfx_core::model::{AnyModel, GaussianProcess, GpConfig, Model, ModelKind, Samples};
use rfx_core::plan::Strategy;
use rfx_lab::{Testbed, preset};
use rfx_sim::EnvKind;

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn err(m: &dyn Model, x: &[f64], t: &[f64]) -> Result<(f64, f64)> {
    let p = m.predict(x)?;
    let d = 3;
    let n = t.len() / d;
    let mut e = 0.0;
    let mut s = 0.0f64;
    for i in 0..n {
        e += (0..d)
            .map(|j| (p.mean[i * d + j] - t[i * d + j]).abs())
            .sum::<f64>();
        s = s.max((0..d).map(|j| p.epistemic_std[i * d + j]).sum::<f64>());
    }
    Ok((e / n as f64, s))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let strategy: Strategy = match args.get(1) {
        Some(s) => s.parse()?,
        None => Strategy::Opax,
    };
    let seed: u64 = match args.get(2) {
        Some(s) => s.parse()?,
        None => 0,
    };
    let episodes: usize = match args.get(3) {
        Some(s) => s.parse()?,
        None => 3,
    };
    let mut config = preset::preset(EnvKind::Pendulum, strategy, ModelKind::Gp, episodes, seed);
    config.zero_shot_every = 0;
    // The data of a run as before restarts and the noise floor: warm starts only, 1e-8.
    config.model.gp.restarts = 0;
    config.model.gp.noise_bounds = (1e-8, 10.0);
    let testbed = Testbed::builtin(EnvKind::Pendulum, seed)?;
    let sets = testbed.sets.clone();
    let mut ex = Explorer::new(config.clone(), testbed.system, testbed.sets, vec![])?;
    ex.run(|_| Ok(()))?;
    if let AnyModel::Gp(gp) = ex.any_model() {
        for h in gp.hyperparameters() {
            println!(
                "final hyper: ls {:?} var {:.3e} noise {:.3e}",
                h.kernel.lengthscales, h.kernel.variance, h.noise_variance
            );
        }
    }
    let data = ex.dataset();
    let din = 4;
    let dout = 3;
    let per = data.len() / episodes;
    // One start per fit: the study compares the starts themselves.
    let base = GpConfig {
        restarts: 0,
        ..config.model.gp.clone()
    };
    let mut prev: Option<Vec<rfx_core::model::Hyperparameters>> = None;
    for k in 1..=episodes {
        let n = per * k;
        let s = Samples::new(
            &data.inputs()[..n * din],
            &data.targets()[..n * dout],
            din,
            dout,
        )?;
        let mut starts: Vec<(String, Vec<rfx_core::model::Hyperparameters>)> = vec![];
        if let Some(p) = &prev {
            starts.push(("prev".into(), p.clone()));
        }
        for (l, v) in [(1.0, 1.0), (10.0, 10.0), (100.0, 100.0), (3.0, 1.0)] {
            let mut h = base.initial_hyperparameters(din)?;
            h.kernel.lengthscales = vec![l; din];
            h.kernel.variance = v;
            starts.push((format!("l{l}v{v}"), vec![h; dout]));
        }
        let mut best: Option<(f64, Vec<rfx_core::model::Hyperparameters>)> = None;
        for (name, st) in starts {
            let mut gp = GaussianProcess::new(base.clone())?;
            gp.set_hyperparameters(st)?;
            gp.fit(s)?;
            let truth = sets[0]
                .targets
                .as_ref()
                .ok_or("the reference set has no true transitions")?;
            let (e0, s0) = err(&gp, &sets[0].inputs, truth)?;
            let nl = gp.negative_log_marginal_likelihood();
            let ls: Vec<String> = gp
                .hyperparameters()
                .iter()
                .map(|h| {
                    format!(
                        "[{}] v{:.2}",
                        h.kernel
                            .lengthscales
                            .iter()
                            .map(|l| format!("{l:.2}"))
                            .collect::<Vec<_>>()
                            .join(","),
                        h.kernel.variance
                    )
                })
                .collect();
            println!(
                "eps {k} n {n} start {name:>12}: ref err {e0:.4} max σ {s0:.4}  nlml {:?}  {}",
                nl.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>(),
                ls.join(" | ")
            );
            let tot: f64 = nl.iter().sum();
            if best.as_ref().is_none_or(|b| tot < b.0) {
                best = Some((tot, gp.hyperparameters().to_vec()));
            }
        }
        prev = best.map(|b| b.1);
    }
    Ok(())
}
