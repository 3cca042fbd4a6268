//! H-UCRL as an exploration baseline: with `exploration_task` it plans that zero-shot task's
//! reward (optimistic over η) instead of the information gain, and the settings that cannot
//! mean anything (hucrl without a task, a task the system lacks, a task given to a reward-free
//! strategy) are typed errors naming the setting and what is valid.

use rfx_core::Error;
use rfx_core::explore::{Event, Explorer, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::{IcemConfig, Strategy};
use rfx_sim::EnvKind;

/// A short pendulum run: 4 episodes of 40 steps (episode 0 random), a 3 × 2×32 ensemble,
/// iCEM with horizon 10, 40 candidates and 2 iterations; no zero-shot evaluation.
fn config(strategy: Strategy, task: Option<&str>) -> ExplorerConfig {
    let mut c = ExplorerConfig {
        episodes: 4,
        steps: 40,
        strategy,
        exploration_task: task.map(String::from),
        zero_shot_every: 0,
        seed: 3,
        ..Default::default()
    };
    c.model.kind = ModelKind::Ensemble;
    c.model.ensemble.members = 3;
    c.model.ensemble.hidden = vec![32, 32];
    c.model.ensemble.epochs = 20;
    c.mpc.icem = IcemConfig {
        horizon: 10,
        population: 40,
        elites: 5,
        iterations: 2,
        ..Default::default()
    };
    c
}

fn explorer(c: ExplorerConfig) -> rfx_core::Result<Explorer> {
    let env = EnvKind::Pendulum;
    Explorer::new(
        c,
        env.make().unwrap(),
        env.evaluation_sets(200, 1),
        env.zero_shot().unwrap(),
    )
}

/// The keep-down reward summed over each episode's real steps.
fn keep_down_per_episode(c: ExplorerConfig) -> Vec<f64> {
    let mut e = explorer(c).unwrap();
    let k = e
        .task_names()
        .iter()
        .position(|n| n == "keep-down")
        .unwrap();
    let mut sums = Vec::new();
    e.run(|event| {
        if let Event::Step {
            episode, rewards, ..
        } = event
        {
            sums.resize(episode + 1, 0.0);
            sums[episode] += rewards[k];
        }
        Ok(())
    })
    .unwrap();
    sums
}

#[test]
fn hucrl_explores_on_its_task_and_the_reward_free_strategies_do_not() {
    for seed in [3, 4, 5] {
        let run = |strategy, task| {
            keep_down_per_episode(ExplorerConfig {
                seed,
                ..config(strategy, task)
            })
        };
        let hucrl = run(Strategy::Hucrl, Some("keep-down"));
        let random = run(Strategy::Random, None);
        let opax = run(Strategy::Opax, None);
        eprintln!(
            "seed {seed} keep-down per episode: hucrl {hucrl:.3?}\nrandom {random:.3?}\nopax {opax:.3?}"
        );
        // Episode 0 is random for every strategy: the same steps, the same rewards.
        assert_eq!(hucrl[0], random[0]);
        assert_eq!(hucrl[0], opax[0]);
        let planned = |r: &[f64]| r[1..].iter().sum::<f64>();
        // Planning the keep-down reward keeps the pendulum down better than random torques,
        // and better than planning the information gain, which swings it to where the model
        // is unsure.
        assert!(planned(&hucrl) > planned(&random), "seed {seed}");
        assert!(planned(&hucrl) > planned(&opax), "seed {seed}");
    }
}

/// The InvalidOption `result` fails with: (name, value, expected).
fn invalid<T>(result: rfx_core::Result<T>) -> (String, String, String) {
    match result {
        Err(Error::InvalidOption {
            name,
            value,
            expected,
        }) => (name, value, expected),
        Err(other) => panic!("expected InvalidOption, got {other}"),
        Ok(_) => panic!("expected InvalidOption, got Ok"),
    }
}

#[test]
fn exploration_task_settings_that_mean_nothing_are_typed_errors() {
    // hucrl without a task: refused by the settings alone, before any system is built.
    let (name, value, expected) = invalid(config(Strategy::Hucrl, None).validate());
    assert_eq!(
        (name.as_str(), value.as_str()),
        ("exploration_task", "none")
    );
    assert!(
        expected.contains("zero-shot task") && expected.contains("hucrl"),
        "{expected}"
    );
    // A task given to a reward-free strategy would be ignored silently.
    for strategy in [
        Strategy::Opax,
        Strategy::Orx,
        Strategy::Mean,
        Strategy::Pets,
        Strategy::Random,
    ] {
        let (name, value, expected) = invalid(config(strategy, Some("keep-down")).validate());
        assert_eq!(name, "exploration_task");
        assert_eq!(value, format!("'keep-down' with strategy {strategy}"));
        assert!(
            expected.contains("reward-free") && expected.contains("hucrl"),
            "{expected}"
        );
    }
    // A name the system does not have: the error lists the ones it has.
    let (name, value, expected) = invalid(explorer(config(Strategy::Hucrl, Some("keep-up"))));
    assert_eq!(
        (name.as_str(), value.as_str()),
        ("exploration_task", "'keep-up'")
    );
    assert!(expected.ends_with("swing-up, keep-down"), "{expected}");
    // A system without tasks (a Gymnasium environment, say) has none to explore on.
    let env = EnvKind::Pendulum;
    let none = Explorer::new(
        config(Strategy::Hucrl, Some("keep-down")),
        env.make().unwrap(),
        vec![],
        vec![],
    );
    let (_, _, expected) = invalid(none);
    assert!(expected.contains("has none"), "{expected}");
    // Both names resolve, in the system's order.
    let names = ["swing-up", "keep-down"];
    let c = config(Strategy::Hucrl, Some("swing-up"));
    assert_eq!(c.exploration_task_index(&names).unwrap(), Some(0));
    assert_eq!(
        config(Strategy::Opax, None)
            .exploration_task_index(&names)
            .unwrap(),
        None
    );
}
