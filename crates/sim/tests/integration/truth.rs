//! The true transitions of the built-in systems: what a rollout does from the same point, the
//! same bits with any number of threads, and zero error for a model that is the truth.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::accuracy::SetError;
use rfx_core::model::Prediction;
use rfx_sim::{EnvKind, SystemConfig};

/// `(s, a, s' − s)` of a random-action rollout of `env`'s default (noise-free) system.
fn rollout(env: EnvKind, steps: usize) -> (Vec<f64>, Vec<f64>) {
    let mut system = env.make().unwrap();
    let mut rng = StdRng::seed_from_u64(3);
    let mut obs = system.reset(1).unwrap();
    let (mut inputs, mut deltas) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        let a: Vec<f64> = (0..system.action_dim())
            .map(|_| rng.random_range(-1.0..=1.0))
            .collect();
        let step = system.step(&a).unwrap();
        if step.terminated {
            break;
        }
        inputs.extend(&obs);
        inputs.extend(&a);
        deltas.extend(step.observation.iter().zip(&obs).map(|(n, o)| n - o));
        obs = step.observation;
    }
    (inputs, deltas)
}

#[test]
fn the_truth_is_what_a_rollout_does_from_the_same_point() {
    for env in EnvKind::ALL.iter().copied() {
        let (inputs, deltas) = rollout(env, 300);
        let truth = SystemConfig::default_for(env)
            .true_transitions(&inputs)
            .unwrap();
        assert_eq!(truth.len(), deltas.len());
        // The simulator keeps its state in f32: setting it from an observation rounds it.
        let worst = truth
            .iter()
            .zip(&deltas)
            .map(|(t, d)| (t - d).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{env}: {worst}");
    }
}

#[test]
fn the_truth_has_the_same_bits_with_any_thread_count() {
    for env in EnvKind::ALL.iter().copied() {
        let sets = env.evaluation_sets(1500, 9);
        let config = SystemConfig::default_for(env);
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| config.true_transitions(&sets[1].inputs).unwrap())
        };
        let one = on(1);
        // One Δs per point: the observation's width (the input's minus the action).
        let da = env.make().unwrap().action_dim();
        assert_eq!(one.len(), sets[1].inputs.len() - 1500 * da);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one), bits(&on(2)), "{env}");
        assert_eq!(bits(&one), bits(&on(3)), "{env}");
    }
}

#[test]
fn the_true_dynamics_as_a_model_have_no_error_and_full_coverage() {
    for env in EnvKind::ALL.iter().copied() {
        let config = SystemConfig::default_for(env);
        for set in env.evaluation_sets(2000, 5) {
            let truth = config.true_transitions(&set.inputs).unwrap();
            let d = truth.len() / 2000;
            let mut p = Prediction::zeros(2000, d);
            p.mean.copy_from_slice(&truth);
            let e = SetError::measure(&set.name, &p, &truth, &vec![1.0; d]).unwrap();
            assert_eq!(
                (e.max, e.mean, e.points),
                (0.0, 0.0, 2000),
                "{env} {}",
                set.name
            );
            assert_eq!(e.coverage, vec![1.0; d]);
            assert_eq!(e.coverage_joint, 1.0);
            // And a model that predicts no change is measurably wrong.
            let still = SetError::measure(
                &set.name,
                &Prediction::zeros(2000, d),
                &truth,
                &vec![1.0; d],
            )
            .unwrap();
            assert!(still.mean > 1e-3, "{env} {}: {}", set.name, still.mean);
        }
    }
}

#[test]
fn the_executed_actions_run_open_loop_return_the_episodes_windows() {
    use rfx_core::value_check::window_returns;
    const H: usize = 5;
    for env in EnvKind::ALL.iter().copied() {
        let systems = env.zero_shot_systems();
        for (z, config) in env.zero_shot().unwrap().into_iter().zip(systems) {
            let (mut system, task) = (z.system, z.task);
            let name = format!("{env} {}", task.name());
            let mut rng = StdRng::seed_from_u64(4);
            let mut obs = system.reset(2).unwrap();
            let (mut starts, mut actions, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
            let mut terminated = false;
            let da = system.action_dim();
            for _ in 0..60 {
                let a: Vec<f64> = (0..da).map(|_| rng.random_range(-1.0..=1.0)).collect();
                rewards.push(task.reward(&obs, &a).unwrap());
                starts.extend(&obs);
                actions.extend(&a);
                let step = system.step(&a).unwrap();
                obs = step.observation;
                if step.terminated {
                    terminated = true;
                    break;
                }
            }
            // The balance task's random actions drop the pole; the others run to the limit.
            assert_eq!(terminated, task.name() == "balance", "{name}");
            let windows = window_returns(&rewards, H, terminated).unwrap();
            let n = windows.len();
            // The plan at step t is what was executed from t on (zeros past the episode's end,
            // never reached: the truth terminates where the episode did).
            let plans: Vec<f64> = (0..n)
                .flat_map(|t| {
                    (t * da..(t + H) * da).map(|k| actions.get(k).copied().unwrap_or(0.0))
                })
                .collect();
            let ds = system.observation_dim();
            let open = config
                .open_loop_returns(task.as_ref(), &starts[..n * ds], &plans, H)
                .unwrap();
            assert_eq!(open.len(), n, "{name}");
            assert!(n >= 5, "{name}: {n} windows");
            for (t, (o, w)) in open.iter().zip(&windows).enumerate() {
                // Setting the f32 state from an observation rounds it.
                assert!(
                    (o - w).abs() < 1e-3 * (1.0 + w.abs()),
                    "{name} t={t}: {o} vs {w}"
                );
            }
        }
    }
    // A plan of the wrong length is refused.
    let config = SystemConfig::default_for(EnvKind::Pendulum);
    let task = &EnvKind::Pendulum.tasks()[0];
    assert!(
        config
            .open_loop_returns(task.as_ref(), &[1.0, 0.0, 0.0], &[0.0; 3], 2)
            .is_err()
    );
}

#[test]
fn the_sigma_map_carries_the_truth_of_its_grid() {
    for env in EnvKind::ALL.iter().copied() {
        let config = SystemConfig::default_for(env);
        let map = config.sigma_map().unwrap();
        assert_eq!(
            env.sigma_map().targets,
            None,
            "{env}: the kind alone has no truth"
        );
        let truth = map.targets.as_deref().unwrap();
        let expected = config.true_transitions(&map.inputs).unwrap();
        assert_eq!(truth, expected.as_slice(), "{env}");
        let rows = map.x.len() * map.y.len();
        let d = truth.len() / rows;
        assert_eq!(truth.len(), rows * d, "{env}: one Δs per grid point");
        assert_eq!(d, env.make().unwrap().observation_dim(), "{env}");
        if env == EnvKind::Arm {
            // At rest with no torque and no gravity, the arm stays put everywhere.
            let worst = truth.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!(worst < 1e-5, "{env}: {worst}");
            continue;
        }
        // Hanging at rest (θ = π, θ̇ = 0, no action) stays put; horizontal at rest falls.
        let at = |i: usize, j: usize| &truth[(j * map.x.len() + i) * d..][..d];
        let (hanging, horizontal, still) = (map.x.len() - 1, 3 * (map.x.len() - 1) / 4, 20);
        assert!((map.x[horizontal] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(map.y[still], 0.0);
        let worst = at(hanging, still)
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(worst < 1e-4, "{env}: {:?}", at(hanging, still));
        let speed = at(horizontal, still)[d - 1];
        assert!(speed.abs() > 0.1, "{env}: {:?}", at(horizontal, still));
    }
}

#[test]
fn an_arm_with_other_lengths_gets_its_own_fingertips() {
    use rfx_sim::{ArmConfig, ArmParams};
    let config = SystemConfig::Arm(ArmConfig {
        params: ArmParams {
            lengths: [0.2, 0.05],
            ..Default::default()
        },
        ..Default::default()
    });
    let p = ArmParams {
        lengths: [0.2, 0.05],
        ..Default::default()
    };
    for set in config.evaluation_sets(500, 2).unwrap() {
        for row in set.inputs.chunks_exact(10) {
            let tip = p.fingertip(row[1].atan2(row[0]), row[3].atan2(row[2]));
            assert!((row[6] - tip[0]).abs() < 1e-12 && (row[7] - tip[1]).abs() < 1e-12);
        }
        // The true fingertip change is the change of the fingertip of these lengths: small
        // for a step of at most a few rad/s × 0.02 s on a 0.25 m arm.
        let truth = set.targets.as_deref().unwrap();
        let worst = truth
            .chunks_exact(8)
            .map(|d| d[6].abs().max(d[7].abs()))
            .fold(0.0, f64::max);
        assert!(worst < 0.05, "{}: {worst}", set.name);
    }
}
