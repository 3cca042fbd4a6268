//! GAE(λ) against its closed forms, and the running observation statistics against two-pass
//! statistics of the same rows.

use rfx_core::Error;
use rfx_rl::gae::{End, Gae};
use rfx_rl::normalize::RunningStats;

fn gae(gamma: f64, lambda: f64, r: &[f64], v: &[f64], ends: &[End]) -> (Vec<f64>, Vec<f64>) {
    let (mut adv, mut ret) = (vec![f64::NAN; r.len()], vec![f64::NAN; r.len()]);
    Gae::new(gamma, lambda)
        .unwrap()
        .compute(r, v, ends, &mut adv, &mut ret)
        .unwrap();
    (adv, ret)
}

fn ends_terminating(n: usize) -> Vec<End> {
    let mut ends = vec![End::Continue; n];
    ends[n - 1] = End::Terminated;
    ends
}

const REWARDS: [f64; 5] = [1.0, -0.5, 2.0, 0.25, 3.0];
const VALUES: [f64; 5] = [0.3, 1.2, -0.7, 2.0, 0.9];

#[test]
fn lambda_one_gives_discounted_returns_minus_values() {
    let gamma = 0.9;
    let (adv, ret) = gae(gamma, 1.0, &REWARDS, &VALUES, &ends_terminating(5));
    for t in 0..5 {
        let mc: f64 = (t..5)
            .map(|k| gamma.powi((k - t) as i32) * REWARDS[k])
            .sum();
        assert!(
            (ret[t] - mc).abs() < 1e-12,
            "return {t}: {} vs {mc}",
            ret[t]
        );
        assert!((adv[t] - (mc - VALUES[t])).abs() < 1e-12);
    }
}

#[test]
fn lambda_zero_gives_one_step_td_residuals() {
    let gamma = 0.8;
    let (adv, _) = gae(gamma, 0.0, &REWARDS, &VALUES, &ends_terminating(5));
    for t in 0..5 {
        let next = if t + 1 < 5 { VALUES[t + 1] } else { 0.0 };
        let delta = REWARDS[t] + gamma * next - VALUES[t];
        assert!((adv[t] - delta).abs() < 1e-12);
    }
}

#[test]
fn truncation_bootstraps_and_termination_does_not() {
    let (g, l) = (0.95, 0.9);
    let mut truncated = vec![End::Continue; 5];
    truncated[4] = End::Truncated(4.0);
    let (adv_trunc, _) = gae(g, l, &REWARDS, &VALUES, &truncated);
    let (adv_term, _) = gae(g, l, &REWARDS, &VALUES, &ends_terminating(5));
    // The last step's residual differs by γ·4; earlier steps by that, discounted by (γλ)^k.
    for t in 0..5 {
        let expected = (g * l).powi((4 - t) as i32) * g * 4.0;
        assert!((adv_trunc[t] - adv_term[t] - expected).abs() < 1e-12);
    }
}

#[test]
fn an_episode_boundary_cuts_the_recursion() {
    let (g, l) = (0.99, 0.95);
    let mut ends = vec![End::Continue; 5];
    ends[1] = End::Terminated;
    ends[4] = End::Truncated(-1.5);
    let (adv, ret) = gae(g, l, &REWARDS, &VALUES, &ends);
    let (first, first_ret) = gae(
        g,
        l,
        &REWARDS[..2],
        &VALUES[..2],
        &[End::Continue, End::Terminated],
    );
    let (second, second_ret) = gae(
        g,
        l,
        &REWARDS[2..],
        &VALUES[2..],
        &[End::Continue, End::Continue, End::Truncated(-1.5)],
    );
    assert_eq!(adv, [first, second].concat());
    assert_eq!(ret, [first_ret, second_ret].concat());
}

#[test]
fn bad_gae_inputs_are_typed_errors() {
    for (gamma, lambda) in [(-0.1, 0.9), (1.1, 0.9), (0.9, -0.5), (0.9, f64::NAN)] {
        assert!(matches!(
            Gae::new(gamma, lambda),
            Err(Error::InvalidOption { .. })
        ));
    }
    let gae = Gae::new(0.99, 0.95).unwrap();
    let (mut a, mut r) = (vec![0.0; 2], vec![0.0; 2]);
    let two = [End::Continue, End::Terminated];
    assert!(matches!(
        gae.compute(&[1.0, 2.0], &[0.0], &two, &mut a, &mut r),
        Err(Error::Dimension {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        gae.compute(&[1.0, f64::NAN], &[0.0, 0.0], &two, &mut a, &mut r),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        gae.compute(
            &[1.0, 2.0],
            &[0.0, 0.0],
            &[End::Continue, End::Truncated(f64::INFINITY)],
            &mut a,
            &mut r
        ),
        Err(Error::NonFinite { index: 1, .. })
    ));
    // A segment cannot stop on `Continue`: its bootstrap value would be missing.
    let err = gae
        .compute(
            &[1.0, 2.0],
            &[0.0, 0.0],
            &[End::Continue, End::Continue],
            &mut a,
            &mut r,
        )
        .unwrap_err();
    assert!(err.to_string().contains("Truncated"), "{err}");
    // Empty segments are fine and write nothing.
    gae.compute(&[], &[], &[], &mut [], &mut []).unwrap();
}

/// Rows of a 3-dimensional observation on very different scales.
fn rows(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .flat_map(|_| [next() * 8.0 - 4.0, 1000.0 + next(), next() * 0.1])
        .collect::<Vec<_>>()
}

#[test]
fn batched_statistics_match_two_pass_statistics() {
    let data = rows(1000, 3);
    let mut stats = RunningStats::new(3, f64::INFINITY).unwrap();
    // Batches of uneven sizes, including an empty one.
    let mut start = 0;
    for size in [1, 0, 17, 300, 2, 680] {
        stats
            .update(&data[start * 3..(start + size) * 3], size)
            .unwrap();
        start += size;
    }
    assert_eq!(stats.count(), 1000.0);
    let variance = stats.variance();
    for (j, (running_mean, running_var)) in stats.mean().iter().zip(&variance).enumerate() {
        let column: Vec<f64> = data.iter().skip(j).step_by(3).copied().collect();
        let mean = column.iter().sum::<f64>() / 1000.0;
        let var = column.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 1000.0;
        assert!(
            (running_mean - mean).abs() <= 1e-12 * mean.abs().max(1.0),
            "mean {j}"
        );
        assert!(
            (running_var - var).abs() <= 1e-9 * var,
            "variance {j}: {running_var} vs {var}"
        );
    }
    // Normalised, each column has mean ≈ 0 and variance ≈ 1.
    let mut z = vec![0.0; data.len()];
    stats.normalize(&data, &mut z).unwrap();
    for j in 0..3 {
        let column: Vec<f64> = z.iter().skip(j).step_by(3).copied().collect();
        let mean = column.iter().sum::<f64>() / 1000.0;
        let var = column.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 1000.0;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-3,
            "column {j}: {mean}, {var}"
        );
    }
}

#[test]
fn the_same_batches_in_the_same_order_give_the_same_bits() {
    let data = rows(200, 8);
    let run = || {
        let mut stats = RunningStats::new(3, 5.0).unwrap();
        for chunk in data.chunks(3 * 40) {
            stats.update(chunk, chunk.len() / 3).unwrap();
        }
        stats
    };
    assert_eq!(run(), run());
}

#[test]
fn normalised_values_are_clipped_and_constant_inputs_map_to_zero() {
    let mut stats = RunningStats::new(2, 3.0).unwrap();
    stats.update(&[0.0, 7.0, 2.0, 7.0], 2).unwrap(); // column 0: mean 1, variance 1; column 1 constant
    let mut out = [0.0; 4];
    stats
        .normalize(&[100.0, 7.0, -100.0, 7.0], &mut out)
        .unwrap();
    assert_eq!(out, [3.0, 0.0, -3.0, 0.0]);
}

#[test]
fn bad_statistics_inputs_are_typed_errors() {
    assert!(matches!(
        RunningStats::new(0, 5.0),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        RunningStats::new(2, 0.0),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        RunningStats::new(2, f64::NAN),
        Err(Error::InvalidOption { .. })
    ));
    let mut stats = RunningStats::new(2, 5.0).unwrap();
    assert!(matches!(
        stats.update(&[1.0, 2.0, 3.0], 2),
        Err(Error::Dimension {
            expected: 4,
            got: 3,
            ..
        })
    ));
    assert!(matches!(
        stats.update(&[1.0, f64::NAN], 1),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        stats.update(&[], usize::MAX),
        Err(Error::InvalidOption { .. })
    ));
    let mut out = [0.0; 3];
    assert!(matches!(
        stats.normalize(&[1.0, 2.0, 3.0], &mut out),
        Err(Error::Dimension { .. })
    ));
    let mut out = [0.0; 2];
    assert!(matches!(
        stats.normalize(&[1.0, f64::INFINITY], &mut out),
        Err(Error::NonFinite { .. })
    ));
    // A failed update leaves the statistics as they were.
    assert_eq!(stats.count(), 0.0);
}

use rfx_rl::net::{Activation, Net, Tape};

/// L = Σ_i c_i · y_i with fixed coefficients, so that ∂L/∂y = c.
fn weighted_loss(net: &Net, x: &[f64], rows: usize, c: &[f64]) -> f64 {
    let mut tape = Tape::default();
    let y = net.forward(x, rows, &mut tape).unwrap();
    y.iter().zip(c).map(|(y, c)| y * c).sum()
}

fn check_gradients(activation: Activation) {
    let rows = 3;
    let mut net = Net::new(&[4, 7, 5, 2], activation, 11).unwrap();
    // Move off the initialisation (tiny last layer, zero biases) so every term matters.
    for (i, p) in net.params_mut().iter_mut().enumerate() {
        *p += 0.1 * ((i as f64) * 0.7).sin();
    }
    let x: Vec<f64> = (0..rows * 4).map(|i| ((i as f64) * 1.3).cos()).collect();
    let c: Vec<f64> = (0..rows * 2).map(|i| 1.0 - 0.4 * i as f64).collect();
    let mut tape = Tape::default();
    net.forward(&x, rows, &mut tape).unwrap();
    let mut grad_params = vec![0.0; net.param_count()];
    let mut grad_input = vec![0.0; x.len()];
    net.backward(&tape, &c, &mut grad_params, Some(&mut grad_input))
        .unwrap();
    let h = 1e-6;
    for (k, analytic) in grad_params.iter().enumerate() {
        let (mut plus, mut minus) = (net.clone(), net.clone());
        plus.params_mut()[k] += h;
        minus.params_mut()[k] -= h;
        let fd =
            (weighted_loss(&plus, &x, rows, &c) - weighted_loss(&minus, &x, rows, &c)) / (2.0 * h);
        assert!(
            (fd - analytic).abs() < 1e-7,
            "{activation:?} parameter {k}: {fd} vs {analytic}"
        );
    }
    for (k, analytic) in grad_input.iter().enumerate() {
        let (mut plus, mut minus) = (x.clone(), x.clone());
        plus[k] += h;
        minus[k] -= h;
        let fd = (weighted_loss(&net, &plus, rows, &c) - weighted_loss(&net, &minus, rows, &c))
            / (2.0 * h);
        assert!(
            (fd - analytic).abs() < 1e-7,
            "{activation:?} input {k}: {fd} vs {analytic}"
        );
    }
    // Without an input gradient the parameter gradient is the same, and it accumulates.
    let mut again = grad_params.clone();
    net.backward(&tape, &c, &mut again, None).unwrap();
    for (a, g) in again.iter().zip(&grad_params) {
        assert!(
            (a - 2.0 * g).abs() <= 1e-14 * g.abs().max(1e-300),
            "{a} vs 2 × {g}"
        );
    }
}

#[test]
fn net_gradients_match_finite_differences() {
    check_gradients(Activation::Tanh);
    // x is far from the kinks, so ReLU's derivative is defined at every pre-activation here.
    check_gradients(Activation::Relu);
}

#[test]
fn net_initialisation_repeats_for_a_seed_and_starts_near_zero() {
    let a = Net::new(&[5, 64, 64, 1], Activation::Tanh, 3).unwrap();
    assert_eq!(a, Net::new(&[5, 64, 64, 1], Activation::Tanh, 3).unwrap());
    assert_ne!(a, Net::new(&[5, 64, 64, 1], Activation::Tanh, 4).unwrap());
    assert_eq!(a.param_count(), 5 * 64 + 64 + 64 * 64 + 64 + 64 + 1);
    let mut tape = Tape::default();
    let y = a
        .forward(&[1.0, -1.0, 0.5, 2.0, -2.0], 1, &mut tape)
        .unwrap();
    assert!(y[0].abs() < 0.05, "a new network's output {}", y[0]);
}

#[test]
fn bad_net_inputs_are_typed_errors() {
    for sizes in [&[][..], &[3][..], &[3, 0, 1][..], &[0, 4][..]] {
        assert!(
            matches!(
                Net::new(sizes, Activation::Tanh, 0),
                Err(Error::InvalidOption { .. })
            ),
            "{sizes:?}"
        );
    }
    let err = Net::new(&[usize::MAX, 2], Activation::Tanh, 0).unwrap_err();
    assert!(
        matches!(err, Error::InvalidOption { .. } | Error::Memory { .. }),
        "{err}"
    );
    let net = Net::new(&[2, 3, 1], Activation::Relu, 0).unwrap();
    let mut tape = Tape::default();
    assert!(matches!(
        net.forward(&[1.0, 2.0, 3.0], 2, &mut tape),
        Err(Error::Dimension {
            expected: 4,
            got: 3,
            ..
        })
    ));
    assert!(matches!(
        net.forward(&[1.0, f64::NAN], 1, &mut tape),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        net.forward(&[], usize::MAX, &mut tape),
        Err(Error::InvalidOption { .. })
    ));
    // A backward pass needs a forward pass of this network, and buffers of the right sizes.
    let mut grads = vec![0.0; net.param_count()];
    assert!(matches!(
        net.backward(&Tape::default(), &[1.0], &mut grads, None),
        Err(Error::InvalidOption { .. })
    ));
    net.forward(&[1.0, 2.0], 1, &mut tape).unwrap();
    assert!(matches!(
        net.backward(&tape, &[1.0, 1.0], &mut grads, None),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        net.backward(&tape, &[1.0], &mut grads[1..], None),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        net.backward(&tape, &[1.0], &mut grads, Some(&mut [0.0; 3])),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        net.backward(&tape, &[f64::NAN], &mut grads, None),
        Err(Error::NonFinite { .. })
    ));
    let other = Net::new(&[3, 3, 1], Activation::Relu, 0).unwrap();
    assert!(matches!(
        other.backward(&tape, &[1.0], &mut grads, None),
        Err(Error::InvalidOption { .. } | Error::Dimension { .. })
    ));
}

use rfx_rl::dist::{Categorical, Gaussian};

fn fd(f: impl Fn(&[f64]) -> f64, at: &[f64]) -> Vec<f64> {
    let h = 1e-6;
    (0..at.len())
        .map(|k| {
            let (mut plus, mut minus) = (at.to_vec(), at.to_vec());
            plus[k] += h;
            minus[k] -= h;
            (f(&plus) - f(&minus)) / (2.0 * h)
        })
        .collect()
}

fn close(a: &[f64], b: &[f64], what: &str) {
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() < 1e-7, "{what}[{k}]: {x} vs {y}");
    }
}

const MEAN: [f64; 3] = [0.3, -1.2, 2.0];
const LOG_STD: [f64; 3] = [-0.5, 0.2, 0.0];
const OLD_MEAN: [f64; 3] = [0.1, -1.0, 2.5];
const OLD_LOG_STD: [f64; 3] = [-0.3, 0.1, -0.2];

#[test]
fn gaussian_gradients_match_finite_differences() {
    let action = [0.5, -0.4, 1.1];
    let g = Gaussian {
        mean: &MEAN,
        log_std: &LOG_STD,
    };
    let (mut dm, mut ds) = ([0.0; 3], [0.0; 3]);
    g.log_prob_grad(&action, 2.0, &mut dm, &mut ds);
    let fd_m = fd(
        |m| {
            2.0 * Gaussian {
                mean: m,
                log_std: &LOG_STD,
            }
            .log_prob(&action)
        },
        &MEAN,
    );
    let fd_s = fd(
        |s| {
            2.0 * Gaussian {
                mean: &MEAN,
                log_std: s,
            }
            .log_prob(&action)
        },
        &LOG_STD,
    );
    close(&dm, &fd_m, "d log p / d mean");
    close(&ds, &fd_s, "d log p / d log_std");

    let old = Gaussian {
        mean: &OLD_MEAN,
        log_std: &OLD_LOG_STD,
    };
    let (mut dm, mut ds) = ([0.0; 3], [0.0; 3]);
    old.kl_grad_other(&g, 1.0, &mut dm, &mut ds);
    let fd_m = fd(
        |m| {
            old.kl(&Gaussian {
                mean: m,
                log_std: &LOG_STD,
            })
        },
        &MEAN,
    );
    let fd_s = fd(
        |s| {
            old.kl(&Gaussian {
                mean: &MEAN,
                log_std: s,
            })
        },
        &LOG_STD,
    );
    close(&dm, &fd_m, "d KL / d mean");
    close(&ds, &fd_s, "d KL / d log_std");
    let fd_entropy = fd(
        |s| {
            Gaussian {
                mean: &MEAN,
                log_std: s,
            }
            .entropy()
        },
        &LOG_STD,
    );
    close(&fd_entropy, &[1.0; 3], "d entropy / d log_std");
}

#[test]
fn gaussian_kl_is_zero_for_equal_and_the_mean_term_alone_for_equal_stds() {
    let g = Gaussian {
        mean: &MEAN,
        log_std: &LOG_STD,
    };
    assert_eq!(g.kl(&g), 0.0);
    let old = Gaussian {
        mean: &OLD_MEAN,
        log_std: &OLD_LOG_STD,
    };
    assert!(old.kl(&g) > 0.0 && g.kl(&old) > 0.0);
    // With the same std (a state-independent log-std, as the SA regulariser compares π at s̄
    // and at s), the KL is Σ (μ(s̄) − μ(s))² / 2σ².
    let shifted = Gaussian {
        mean: &OLD_MEAN,
        log_std: &LOG_STD,
    };
    let expected: f64 = (0..3)
        .map(|j| (MEAN[j] - OLD_MEAN[j]).powi(2) / (2.0 * (2.0 * LOG_STD[j]).exp()))
        .sum();
    assert!((g.kl(&shifted) - expected).abs() < 1e-12);
    // Entropy of a standard normal per dimension: ½ log 2πe.
    let standard = Gaussian {
        mean: &[0.0],
        log_std: &[0.0],
    };
    assert!(
        (standard.entropy() - 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln()).abs()
            < 1e-12
    );
}

#[test]
fn categorical_gradients_match_finite_differences() {
    let logits = [0.5, -1.0, 2.0, 0.0];
    let old_logits = [0.0, 0.3, 1.0, -0.5];
    let c = Categorical::new(&logits);
    let mut d = [0.0; 4];
    c.log_prob_grad(2, 1.5, &mut d);
    close(
        &d,
        &fd(|l| 1.5 * Categorical::new(l).log_prob(2), &logits),
        "d log p / d logits",
    );
    let mut d = [0.0; 4];
    c.entropy_grad(1.0, &mut d);
    close(
        &d,
        &fd(|l| Categorical::new(l).entropy(), &logits),
        "d entropy / d logits",
    );
    let old = Categorical::new(&old_logits);
    let mut d = [0.0; 4];
    old.kl_grad_other(&c, 1.0, &mut d);
    close(
        &d,
        &fd(|l| old.kl(&Categorical::new(l)), &logits),
        "d KL / d logits",
    );
}

#[test]
fn categorical_is_normalised_and_stable_for_large_logits() {
    let c = Categorical::new(&[1000.0, 999.0, -1000.0]);
    let p = c.probs();
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(p.iter().all(|p| p.is_finite()));
    assert_eq!(c.mode(), 0);
    assert_eq!(c.len(), 3);
    assert_eq!(c.log_prob(3), f64::NEG_INFINITY);
    assert_eq!(c.kl(&c), 0.0);
    let uniform = Categorical::new(&[0.0; 4]);
    assert!((uniform.entropy() - 4f64.ln()).abs() < 1e-12);
    assert!(Categorical::new(&[2.0, 0.0]).kl(&uniform_two()) > 0.0);
}

fn uniform_two() -> Categorical {
    Categorical::new(&[0.0, 0.0])
}

use rfx_rl::adam::{Adam, clip_global_norm};

#[test]
fn adam_first_step_moves_each_parameter_by_the_learning_rate() {
    // Bias correction makes the first step lr · g / (|g| + ε) per parameter.
    let mut p = [1.0, -2.0, 0.5];
    let mut adam = Adam::new(3, 0.01).unwrap();
    adam.step(&mut p, &[4.0, -0.001, 0.0]).unwrap();
    assert!((p[0] - (1.0 - 0.01)).abs() < 1e-9);
    assert!((p[1] - (-2.0 + 0.01 * 0.001 / (0.001 + 1e-8))).abs() < 1e-12);
    assert_eq!(p[2], 0.5);
    assert_eq!(adam.steps(), 1);
}

#[test]
fn adam_minimises_an_ill_conditioned_quadratic() {
    // f = ½ Σ k_i (p_i − t_i)², curvatures 1000× apart.
    let (k, t) = ([100.0, 1.0, 0.1], [1.0, -2.0, 3.0]);
    let mut p = [0.0; 3];
    let mut adam = Adam::new(3, 0.05).unwrap();
    for _ in 0..3000 {
        let g: Vec<f64> = (0..3).map(|i| k[i] * (p[i] - t[i])).collect();
        adam.step(&mut p, &g).unwrap();
    }
    for (p, t) in p.iter().zip(t) {
        assert!((p - t).abs() < 1e-4, "{p} vs {t}");
    }
}

#[test]
fn clipping_scales_to_the_norm_and_leaves_small_gradients() {
    let mut g = [3.0, 4.0];
    assert_eq!(clip_global_norm(&mut g, 1.0), 5.0);
    assert!((g[0] - 0.6).abs() < 1e-15 && (g[1] - 0.8).abs() < 1e-15);
    let mut small = [0.3, 0.4];
    assert_eq!(clip_global_norm(&mut small, 1.0), 0.5);
    assert_eq!(small, [0.3, 0.4]);
    let mut any = [1e300, 1e300];
    clip_global_norm(&mut any, f64::INFINITY);
    assert_eq!(any, [1e300, 1e300]);
}

#[test]
fn bad_adam_inputs_are_typed_errors() {
    for lr in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(Adam::new(2, lr), Err(Error::InvalidOption { .. })),
            "{lr}"
        );
    }
    assert!(matches!(
        Adam::with_epsilon(2, 0.1, 0.0),
        Err(Error::InvalidOption { .. })
    ));
    assert!(Adam::new(usize::MAX, 0.1).is_err());
    let mut adam = Adam::new(2, 0.1).unwrap();
    assert!(matches!(
        adam.step(&mut [0.0; 3], &[0.0; 2]),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        adam.step(&mut [0.0; 2], &[0.0; 1]),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        adam.step(&mut [0.0; 2], &[f64::NAN, 0.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        adam.set_lr(-0.1),
        Err(Error::InvalidOption { .. })
    ));
    assert_eq!(adam.steps(), 0);
}

use rfx_core::{Bounds, Step, System, Task};
use rfx_rl::env::{SystemReward, VecEnv};

/// A world that pays `pay` per step (or nothing of its own, `None`) and ends after 3 steps.
struct Paying {
    pay: Option<f64>,
    t: usize,
}

impl System for Paying {
    fn name(&self) -> &str {
        "paying"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(1)
    }
    fn observation_bounds(&self) -> Bounds {
        Bounds::unbounded(1)
    }
    fn dt(&self) -> f64 {
        1.0
    }
    fn reset(&mut self, _: u64) -> rfx_core::Result<Vec<f64>> {
        self.t = 0;
        Ok(vec![0.0])
    }
    fn step(&mut self, _: &[f64]) -> rfx_core::Result<Step> {
        self.t += 1;
        Ok(Step {
            observation: vec![self.t as f64],
            terminated: self.t >= 3,
            reward: self.pay,
        })
    }
}

#[test]
fn worlds_that_reward_themselves_are_paid_their_own_reward() {
    let task = SystemReward::new(1, 1);
    assert!(task.is_system_reward());
    assert!(task.reward(&[0.0], &[0.0]).is_err());
    let worlds: Vec<Box<dyn System>> = vec![
        Box::new(Paying {
            pay: Some(2.0),
            t: 0,
        }),
        Box::new(Paying {
            pay: Some(-1.0),
            t: 0,
        }),
    ];
    let mut env = VecEnv::new(worlds, 10, 0).unwrap();
    let mut ended = Vec::new();
    for _ in 0..3 {
        let step = env.step(&[0.0, 0.0], &task).unwrap();
        assert_eq!(step.rewards, vec![2.0, -1.0]);
        ended.extend(step.ended.iter().map(|e| e.reward));
    }
    assert_eq!(ended, vec![6.0, -3.0]);
    // A world with no reward of its own, or a non-finite one, is an error naming it.
    for pay in [None, Some(f64::NAN)] {
        let worlds: Vec<Box<dyn System>> = vec![Box::new(Paying { pay, t: 0 })];
        let mut env = VecEnv::new(worlds, 10, 0).unwrap();
        let e = env.step(&[0.0], &task).unwrap_err().to_string();
        assert!(e.contains("system reward") && e.contains("paying"), "{e}");
    }
}
