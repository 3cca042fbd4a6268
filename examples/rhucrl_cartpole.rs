//! prototype
use rfx::core::explore::{Explorer, ModelKind};
use rfx::core::plan::{RobustStrategy, Strategy};
use rfx::core::robust::{ModelSearchConfig, PolicyKind, SearchConfig, SearchMethod, search_on_model, worst_case};
use rfx::core::{Disturbable, JointInputs, System};
use rfx::sim::{CartPole, CartPoleBalance, CartPoleConfig, EnvKind};

fn main() -> rfx::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let bound: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(3.0);
    let episodes: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(20);
    let seed: u64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(0);
    let inducing: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(50);
    let make = move || -> rfx::core::Result<CartPole> {
        CartPole::new(CartPoleConfig { disturbance_bound: bound, ..CartPoleConfig::balance() })
            .map_err(|e| rfx::core::Error::System { system: "cartpole".into(), source: Box::new(e) })
    };
    let t = std::time::Instant::now();
    let mut config = rfx::explore::preset(EnvKind::CartPole, Strategy::Random, ModelKind::SparseGp, episodes, seed);
    config.steps = 200;
    config.zero_shot_every = 0;
    config.model.sparse_gp.inducing_points = inducing;
    let joint = JointInputs::new(Box::new(make()?))?;
    let mut explorer = Explorer::new(config, Box::new(joint), vec![], vec![])?;
    explorer.run(|_| Ok(()))?;
    let alpha = explorer.alpha().to_vec();
    let model = explorer.into_model();
    eprintln!("model {:.1}s alpha {alpha:?}", t.elapsed().as_secs_f64());
    let starts: Vec<Vec<f64>> = (0..4).map(|k| make()?.reset(1000 + k)).collect::<rfx::core::Result<_>>()?;
    let task = CartPoleBalance::default();
    let dmake = || -> rfx::core::Result<Box<dyn Disturbable>> { Ok(Box::new(make()?)) };
    for strategy in [RobustStrategy::RhUcrl, RobustStrategy::Hucrl, RobustStrategy::Maximin, RobustStrategy::DomainRandomization] {
        let t = std::time::Instant::now();
        let mut c = ModelSearchConfig { strategy, ..Default::default() };
        c.agent.seed = seed;
        c.adversary.seed = seed + 100;
        let found = search_on_model(model.as_ref(), &alpha, &task, &starts, 1, 1, &c)?;
        let secs = t.elapsed().as_secs_f64();
        let adv = SearchConfig { method: SearchMethod::Ars, iterations: 20, population: 8, elites: 4, episodes: 2, steps: 200, seed: 7, ..Default::default() };
        let wc = worst_case(&dmake, &task, PolicyKind::Linear, &found.params, &adv, 10, 200, 5000)?;
        eprintln!("{strategy}: {secs:.1}s value {:.1} rounds {:?} -> true average {:.1} worst {:.1}", found.value,
            found.rounds.iter().map(|r| (r.score.round(), r.pessimistic.round())).collect::<Vec<_>>(), wc.average, wc.worst);
    }
    Ok(())
}
