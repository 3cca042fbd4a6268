//! `rfx rl`'s application layer: agent files, run logs, interrupted runs, settings errors and
//! the protocol's medians.

use rfx_core::record::RunLog;
use rfx_lab::rl::{self, AgentFile, Algorithm, AttackRow, RlConfig, RlEnv};
use rfx_lab::session::LogTarget;
use rfx_lab::settings::Layer;
use rfx_rl::attack::AttackKind;

use crate::common::log_dir;

fn smoke(algorithm: Algorithm) -> RlConfig {
    let mut c = RlConfig {
        algorithm,
        steps: 2048,
        ..RlConfig::default()
    };
    c.evaluation.episodes = 2;
    c.evaluation.epsilons = vec![0.3];
    c.evaluation.adversary_steps = 2048;
    c.evaluation.std_episodes = 5;
    c.dqn.learning_starts = 500;
    c
}

#[test]
fn an_agent_file_round_trips_and_acts_the_same() {
    let dir = log_dir("rl-agent");
    for algorithm in [Algorithm::Ppo, Algorithm::Dqn] {
        let trained = rl::train(&smoke(algorithm), None, |_| Ok(())).unwrap();
        let path = dir.join(format!("{algorithm}.json"));
        trained.file.save(&path).unwrap();
        let back = AgentFile::load(&path).unwrap();
        assert_eq!(back, trained.file);
        let obs: Vec<f64> = (0..5 * 7)
            .map(|i| ((i * 13 % 9) as f64 - 4.0) / 20.0)
            .collect();
        let a = trained.file.agent.as_agent().act(&obs, 7).unwrap();
        let b = back.agent.as_agent().act(&obs, 7).unwrap();
        assert_eq!(a, b);
        // The same evaluation from the loaded file gives the same returns.
        let eval = trained.file.config.evaluation.clone();
        let rows = rl::attack(&back, &eval, &[0.3], 0, None, |_| Ok(())).unwrap();
        assert_eq!(rows[0].returns, trained.nominal.returns, "{algorithm}");
    }
}

#[test]
fn a_file_that_is_not_an_agent_is_refused_with_what_it_is() {
    let dir = log_dir("rl-not-agent");
    let path = dir.join("settings.json");
    std::fs::write(&path, r#"{"format": "something-else", "steps": 3}"#).unwrap();
    let err = AgentFile::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("not an agent file") && err.contains("rfx-rl-agent"),
        "{err}"
    );
    std::fs::write(&path, "not json").unwrap();
    let err = AgentFile::load(&path).unwrap_err().to_string();
    assert!(err.contains("not an agent file"), "{err}");
}

#[test]
fn the_run_log_holds_every_iteration_and_the_attacked_and_unattacked_returns() {
    let dir = log_dir("rl-log");
    let path = dir.join("run.mcap");
    let config = RlConfig {
        steps: 4096,
        ..smoke(Algorithm::Ppo)
    };
    let (trained, rows) = rl::train_attacked(
        &config,
        Some(&LogTarget::file(&path)),
        &[0.3],
        |_| Ok(()),
        |_| Ok(()),
    )
    .unwrap();
    assert_eq!(trained.log.as_deref(), Some(path.as_path()));
    let log = RunLog::open(&path).unwrap();
    assert!(rl::is_rl_log(&log));
    assert_eq!(log.count("/rl/iteration"), trained.history.len());
    assert_eq!(trained.history.len(), 2);
    // The unattacked returns after training, then the attack table (its own unattacked row
    // and one row per attack).
    assert_eq!(log.count("/rl/evaluation"), 1 + rows.len());
    assert_eq!(rows.len(), 1 + config.evaluation.attacks.len());
    let text = rfx_lab::inspect::inspect(&log).unwrap();
    assert!(
        text.contains("[iterations] 2") && text.contains("divergence"),
        "{text}"
    );
}

/// ATLA-SA: the black-box protagonist carries A-PPO's regulariser, ATLA's does not; the
/// adversary never does.
#[test]
fn the_regularized_black_box_regularizes_its_protagonist_only() {
    let regularizer = |algorithm: Algorithm| {
        let mut config = RlConfig {
            steps: 256,
            epsilon: 0.5,
            ..smoke(algorithm)
        };
        // Two short iterations of each learner.
        config.ppo.envs = 2;
        config.ppo.steps_per_env = 64;
        config.alternation.adversary.envs = 2;
        config.alternation.adversary.steps_per_env = 64;
        config.alternation.protagonist_iterations = 1;
        config.alternation.adversary_iterations = 1;
        let trained = rl::train(&config, None, |_| Ok(())).unwrap();
        let of = |who: &str| -> Vec<f64> {
            trained
                .history
                .iter()
                .filter(|m| m.learner == who)
                .map(|m| m.regularizer)
                .collect()
        };
        assert_eq!(of("protagonist").len(), 2, "{:?}", trained.history);
        assert!(of("adversary").iter().all(|&r| r == 0.0));
        of("protagonist")
    };
    assert!(
        regularizer(Algorithm::APpoBlackBoxSa)
            .iter()
            .all(|&r| r > 0.0)
    );
    assert!(
        regularizer(Algorithm::APpoBlackBox)
            .iter()
            .all(|&r| r == 0.0)
    );
    let row = "a-ppo-bb-sa".parse::<Algorithm>().unwrap();
    assert!(row.trains_at_epsilon() && row.is_alternating() && row.is_regularized());
}

#[test]
fn an_interrupted_run_finishes_its_log_as_failed_with_the_iterations_before() {
    let dir = log_dir("rl-interrupt");
    let path = dir.join("run.mcap");
    let config = RlConfig {
        steps: 8192,
        ..smoke(Algorithm::Ppo)
    };
    let mut seen = 0;
    let err = rl::train(&config, Some(&LogTarget::file(&path)), |_| {
        seen += 1;
        if seen == 2 {
            Err(rfx_core::Error::Interrupted {
                reason: "test".into(),
            })
        } else {
            Ok(())
        }
    })
    .unwrap_err();
    assert!(err.to_string().contains("interrupted"), "{err}");
    let log = RunLog::open(&path).unwrap();
    assert_eq!(log.count("/rl/iteration"), 2);
    match log.end {
        Some(rfx_core::record::RunEnd::Failed(e)) => assert!(e.contains("interrupted"), "{e}"),
        other => panic!("expected a failed end, got {other:?}"),
    }
}

#[test]
fn bad_rl_settings_name_the_setting() {
    let check = |toml: &str, needle: &str| {
        let err = rl::configure([Layer::toml("test", toml).unwrap()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(needle),
            "`{toml}`: `{err}` should name `{needle}`"
        );
    };
    check("epsilon = -0.1", "epsilon");
    check("steps = 0", "steps");
    check("[ppo]\ngamma = 1.5", "gamma");
    check("[ppo]\nhidden = []\nminibatch = 99999", "minibatch");
    check("[dqn]\nminibatch = 64\nbuffer = 10", "minibatch");
    check("env = \"pendulum\"\nalgorithm = \"ddqn\"", "discrete");
    check("[evaluation]\nepsilons = []", "epsilons");
    check("[evaluation]\np_attack = 2.0", "p_attack");
    check("algorithm = \"sac\"", "a-ppo");
    check("[ppo]\nlearning_rate = 0.1", "learning_rate");
    check("[ppo.objective]\nkind = \"trpo\"", "adaptive-kl");
    check("[ppo.objective]\nclip_range = 0.0", "clip_range");
    // A file switches the objective's kind without restating the other kind's settings.
    let c = rl::configure([Layer::toml("test", "[a_ppo.objective]\nkind = \"clip\"").unwrap()])
        .unwrap();
    assert_eq!(c.a_ppo.objective, rfx_rl::ppo::Objective::clip(0.2));
}

fn row(algorithm: Algorithm, seed: u64, epsilon: f64, attack: AttackKind, mean: f64) -> AttackRow {
    AttackRow {
        env: RlEnv::CartPole,
        algorithm,
        variant: "clip".into(),
        seed,
        train_epsilon: 0.0,
        train_p_attack: 1.0,
        epsilon,
        attack,
        p_attack: 1.0,
        mean,
        std: 0.0,
        returns: vec![mean],
    }
}

#[test]
fn the_protocol_reports_medians_of_each_agents_strongest_attack() {
    use AttackKind::{Divergence, None, Random};
    let mut rows = Vec::new();
    // Three seeds: nominal 500, 400, 300; the strongest attack differs per seed.
    for (seed, nominal, random, divergence) in [
        (0, 500.0, 450.0, 100.0),
        (1, 400.0, 200.0, 390.0),
        (2, 300.0, 250.0, 260.0),
    ] {
        rows.push(row(Algorithm::Ppo, seed, 0.0, None, nominal));
        rows.push(row(Algorithm::Ppo, seed, 0.3, Random, random));
        rows.push(row(Algorithm::Ppo, seed, 0.3, Divergence, divergence));
    }
    let s = rl::summarize(&rows);
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].seeds, 3);
    assert_eq!(s[0].nominal, 400.0);
    // Strongest per seed: 100, 200, 250; their median.
    assert_eq!(s[0].strongest, 200.0);
    assert_eq!(s[0].kept, 0.5);
    assert_eq!(s[0].per_attack, vec![(Random, 250.0), (Divergence, 260.0)]);
}

#[test]
fn the_variant_names_the_settings_that_tell_agents_apart() {
    let of = |algorithm: Algorithm, edit: &dyn Fn(&mut RlConfig)| {
        let mut c = RlConfig {
            algorithm,
            ..RlConfig::default()
        };
        edit(&mut c);
        c.variant()
    };
    assert_eq!(of(Algorithm::Ppo, &|_| {}), "clip");
    assert_eq!(of(Algorithm::APpo, &|_| {}), "adaptive-kl w1 pgd10");
    assert_eq!(of(Algorithm::Dqn, &|_| {}), "-");
    assert_eq!(of(Algorithm::APpoBlackBox, &|_| {}), "clip alt5+5");
    let light = |c: &mut RlConfig| {
        c.a_ppo.objective = rfx_rl::ppo::Objective::clip(0.2);
        c.a_ppo.weight = 0.1;
        c.a_ppo.ramp = 0.5;
        c.noise = 0.25;
    };
    assert_eq!(
        of(Algorithm::APpo, &light),
        "clip w0.1 pgd10 ramp0.5 noise0.25"
    );
    assert_eq!(
        of(Algorithm::APpoBlackBoxSa, &light),
        "clip w0.1 pgd10 ramp0.5 alt5+5 noise0.25"
    );
    // PPO's own settings are not A-PPO's: its objective is `[ppo]`'s.
    assert_eq!(of(Algorithm::Ppo, &light), "clip noise0.25");
}

/// Two variants of one algorithm, or one in two environments, are summarised apart, and a CSV from before the variant
/// column still reads (its rows as variant `?`).
#[test]
fn variants_of_an_algorithm_are_never_pooled() {
    use AttackKind::{None, Random};
    let mut rows = Vec::new();
    for (variant, nominal, attacked) in [
        ("clip w0.1 pgd10", 500.0, 300.0),
        ("clip w1 pgd10", 200.0, 100.0),
    ] {
        for seed in 0..2 {
            for (attack, mean) in [(None, nominal), (Random, attacked)] {
                rows.push(AttackRow {
                    variant: variant.into(),
                    ..row(
                        Algorithm::APpo,
                        seed,
                        if attack == None { 0.0 } else { 0.5 },
                        attack,
                        mean,
                    )
                });
            }
        }
    }
    // One seed of the first variant in another environment: its own group too.
    for (attack, mean) in [(None, 400.0), (Random, 50.0)] {
        rows.push(AttackRow {
            env: RlEnv::CartPoleContinuous,
            variant: "clip w0.1 pgd10".into(),
            ..row(
                Algorithm::APpo,
                0,
                if attack == None { 0.0 } else { 0.5 },
                attack,
                mean,
            )
        });
    }
    let s = rl::summarize(&rows);
    let got: Vec<(RlEnv, &str, usize, f64, f64)> = s
        .iter()
        .map(|s| (s.env, s.variant.as_str(), s.seeds, s.nominal, s.strongest))
        .collect();
    assert_eq!(
        got,
        vec![
            (RlEnv::CartPole, "clip w0.1 pgd10", 2, 500.0, 300.0),
            (RlEnv::CartPole, "clip w1 pgd10", 2, 200.0, 100.0),
            (RlEnv::CartPoleContinuous, "clip w0.1 pgd10", 1, 400.0, 50.0),
        ]
    );
    let back = rl::read_rows_csv(&rl::rows_csv(&rows), "t").unwrap();
    assert_eq!(back, rows);
    let v1 = "env,algorithm,seed,train_epsilon,train_p_attack,epsilon,attack,p_attack,mean,std,returns\n\
              cartpole,ppo,0,0,1,0,none,0,500,0,500\n\
              cartpole,ppo,0,0,1,0.5,random,1,250,0,250\n";
    let old = rl::read_rows_csv(v1, "old.csv").unwrap();
    assert_eq!(old.len(), 2);
    assert!(old.iter().all(|r| r.variant.is_empty()));
    let table = rl::summary_table(&old);
    assert!(
        table.lines().nth(1).is_some_and(|l| l.contains(" ? ")),
        "{table}"
    );
    // A bad number is named by its column in the line as written.
    let bad = rl::rows_csv(&rows[..1]).replace(",500,0,500", ",x,0,500");
    let err = rl::read_rows_csv(&bad, "b.csv").unwrap_err().to_string();
    assert!(err.contains("line 2: field 10"), "{err}");
}

#[test]
fn a_small_comparison_trains_each_algorithm_per_seed_and_a_ppo_per_epsilon() {
    let mut config = smoke(Algorithm::Ppo);
    config.evaluation.epsilons = vec![0.1, 0.3];
    config.evaluation.attacks = vec![AttackKind::Random];
    let mut counts = Vec::new();
    let report = rl::compare(
        &config,
        &[Algorithm::Ppo, Algorithm::APpo],
        0..2,
        &[],
        None,
        |_, so_far| {
            counts.push(so_far.len());
            Ok(())
        },
        || Ok(()),
    )
    .unwrap();
    // Every finished agent's rows are handed over as soon as it is attacked.
    assert_eq!(counts, vec![3, 6, 8, 10, 12, 14]);
    // PPO: 2 seeds × (nominal + 2 ε); A-PPO: 2 seeds × 2 ε × (nominal + 1).
    assert_eq!(report.rows.len(), 2 * 3 + 2 * 2 * 2);
    assert_eq!(report.summaries.len(), 2 + 2);
    assert!(report.table().contains("a-ppo"));
    assert!(report.csv().lines().count() == report.rows.len() + 1);
    // The CSV reads back into the same rows and the same table.
    let back = rl::read_rows_csv(&report.csv(), "test").unwrap();
    assert_eq!(back, report.rows);
    assert_eq!(rl::summary_table(&back), report.table());
    let err = rl::read_rows_csv("a,b\n", "x.csv").unwrap_err().to_string();
    assert!(
        err.contains("x.csv: line 1") && err.contains("rfx rl compare"),
        "{err}"
    );
}

/// The φ table of learned agents: one agent per training level, the diagonal 1, each entry
/// the ratio of the returns, the noise reaching both training and testing.
#[test]
fn the_noise_table_trains_per_level_and_tests_each_agent_at_every_level() {
    let config = smoke(Algorithm::Ppo);
    let levels = [0.0, 1.0];
    let t = rl::noise_table(&config, &levels, &|| Ok(())).unwrap();
    assert_eq!(t.levels, levels);
    assert_eq!(t.std.len(), 5);
    assert_eq!((t.returns.len(), t.phi.len()), (2, 2));
    for i in 0..2 {
        assert_eq!(t.phi[i][i], 1.0);
        for j in 0..2 {
            assert_eq!(t.phi[i][j], t.returns[i][j] / t.returns[j][j]);
        }
    }
    // Training at β = 0 is plain training: the same agent, so the same exact-observation return.
    let plain = rl::train(&config, None, |_| Ok(())).unwrap();
    assert_eq!(plain.nominal.mean, t.returns[0][0]);
    // Noise reaches training: the agent trained at β = 1 differs from the plain one.
    let noisy = rl::train(
        &RlConfig {
            noise: 1.0,
            ..config.clone()
        },
        None,
        |_| Ok(()),
    )
    .unwrap();
    assert_ne!(noisy.file.agent, plain.file.agent);
    // and testing: the plain agent scores differently under noise (a column is not constant).
    assert_ne!(t.returns[0][0], t.returns[1][0]);
    let md = rl::noise_markdown(&[t]);
    assert!(md.contains("| test 1 |"), "{md}");
}

/// The markdown averages the seeds' tables entry by entry.
#[test]
fn the_noise_markdown_is_the_mean_of_the_seeds_tables() {
    let table = |seed: u64, returns: Vec<Vec<f64>>| rl::RlNoiseTable {
        env: RlEnv::CartPole,
        algorithm: Algorithm::Ppo,
        seed,
        levels: vec![0.0, 1.0],
        std: vec![1.0; 5],
        phi: returns
            .iter()
            .map(|row| (0..2).map(|j| row[j] / returns[j][j]).collect())
            .collect(),
        returns,
        seconds: 0.0,
    };
    let md = rl::noise_markdown(&[
        table(0, vec![vec![500.0, 400.0], vec![250.0, 400.0]]),
        table(1, vec![vec![300.0, 200.0], vec![300.0, 100.0]]),
    ]);
    let expected = "
ppo, φ (mean over 2 seeds; rows: test noise, columns: training noise)

| φ | 0 | 1 |
|---|---|---|
| test 0 | 1.00 | 1.50 |
| test 1 | 0.75 | 1.00 |

ppo, mean return (mean over 2 seeds; rows: test noise, columns: training noise)

| mean return | 0 | 1 |
|---|---|---|
| test 0 | 400.0 | 300.0 |
| test 1 | 275.0 | 250.0 |

";
    assert_eq!(md, expected);
}

#[test]
fn bad_noise_settings_are_named_before_training() {
    for levels in [vec![], vec![0.0, -0.5], vec![f64::NAN]] {
        let e = rl::noise_table(&smoke(Algorithm::Ppo), &levels, &|| Ok(()))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("noise level"), "{levels:?}: {e}");
    }
    let e = rl::configure([Layer::toml("n.toml", "noise = -1.0\n").unwrap()])
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("rl noise"), "{e}");
}
