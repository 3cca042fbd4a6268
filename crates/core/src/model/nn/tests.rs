//! Tests of the networks: gradients, the variance heads, AdamW and the activations.

use super::activation::{sigmoid, softplus};
use super::*;
use rand::SeedableRng;

/// An independent f64 implementation of the loss by plain loops over the flat parameters.
fn loss_f64(net: &Mlp, params: &[f64], x: &[f64], y: &[f64], rows: usize, pen: f64) -> f64 {
    weighted_loss_f64(net, params, x, y, rows, pen, &[])
}

/// As [`loss_f64`], each element's NLL multiplied by a constant weight (none: 1).
fn weighted_loss_f64(
    net: &Mlp,
    params: &[f64],
    x: &[f64],
    y: &[f64],
    rows: usize,
    pen: f64,
    weights: &[f64],
) -> f64 {
    let sp = |v: f64| v.max(0.0) + (-v.abs()).exp().ln_1p();
    let d = net.output_dim();
    let mut total = 0.0;
    for r in 0..rows {
        let mut a: Vec<f64> = x[r * net.input_dim()..(r + 1) * net.input_dim()].to_vec();
        for (l, layer) in net.layers().iter().enumerate() {
            let mut z = vec![0.0; layer.outputs];
            for (o, zo) in z.iter_mut().enumerate() {
                *zo = params[layer.biases + o];
                for (i, ai) in a.iter().enumerate() {
                    *zo += ai * params[layer.weights + i * layer.outputs + o];
                }
            }
            a = if l + 1 < net.layers().len() {
                z.iter().map(|v| v / (1.0 + (-v).exp())).collect()
            } else {
                z
            };
        }
        for j in 0..d {
            let raw = a[d + j];
            let lv = match net.bounds_offset() {
                Some(b) => {
                    let (max, min) = (params[b + j], params[b + d + j]);
                    let upper = max - sp(max - raw);
                    min + sp(upper - min)
                }
                None => 2.0 * (sp(raw) + SOFTPLUS_MIN_STD as f64).ln(),
            };
            let res = a[j] - y[r * d + j];
            let w = weights.get(r * d + j).copied().unwrap_or(1.0);
            total += w * (0.5 * (res * res * (-lv).exp() + lv) + HALF_LN_2PI as f64);
        }
    }
    let mut loss = total / rows as f64;
    if let Some(b) = net.bounds_offset() {
        let max: f64 = params[b..b + d].iter().sum();
        let min: f64 = params[b + d..b + 2 * d].iter().sum();
        loss += pen * (max - min);
    }
    loss
}

fn check_gradient(head: VarianceHead) {
    check_weighted_gradient(head, 0.0);
}

/// The backward pass against central differences of the f64 loss, each element's NLL
/// weighted by `exp(beta · lv)` at the current parameters, held constant (β-NLL).
fn check_weighted_gradient(head: VarianceHead, beta: f32) {
    let mut rng = StdRng::seed_from_u64(3);
    let mut net = Mlp::new(3, &[6, 5], 2, head, &mut rng).unwrap();
    if let Some(b) = net.bounds_offset() {
        // Tight bounds so that both soft limits bend the raw output on some rows.
        let p = net.params_mut();
        p[b..b + 2].copy_from_slice(&[0.3, 0.1]);
        p[b + 2..b + 4].copy_from_slice(&[-0.4, -0.2]);
    }
    // Non-zero biases so their gradients are exercised away from the initialisation.
    let dense = net.dense_len();
    for p in &mut net.params_mut()[..dense] {
        *p += rng.random_range(-0.3f32..0.3);
    }
    let rows = 9;
    let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y: Vec<f32> = (0..rows * 2).map(|_| rng.random_range(-1.5..1.5)).collect();
    let pen = 0.01;
    let mut ws = Workspace::new(&net, rows);
    let loss = net.loss_and_grad(&x, &y, rows, pen, beta, &mut ws);
    let weights: Vec<f64> = if beta == 0.0 {
        Vec::new()
    } else {
        ws.logvar[..rows * 2]
            .iter()
            .map(|&lv| (beta as f64 * lv as f64).exp())
            .collect()
    };

    let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let y64: Vec<f64> = y.iter().map(|&v| v as f64).collect();
    let mut p64: Vec<f64> = net.params().iter().map(|&v| v as f64).collect();
    let reference = loss_f64(&net, &p64, &x64, &y64, rows, pen as f64);
    // The f32 forward agrees with the f64 loops to f32 rounding.
    assert!(
        (loss as f64 - reference).abs() < 1e-5 * (1.0 + reference.abs()),
        "{loss} vs {reference}"
    );
    // Central differences on the f64 reference are accurate to ~h² ≈ 1e-10 relative, so
    // the comparison measures the f32 analytic gradient, whose rounding error is ~1e-6
    // of the largest terms; 1e-3 relative (plus 1e-5 absolute for near-zero entries)
    // is far above that and far below what a wrong derivative gives (O(1) relative).
    let h = 1e-5;
    let mut kinds = std::collections::BTreeSet::new();
    for i in 0..p64.len() {
        let keep = p64[i];
        p64[i] = keep + h;
        let up = weighted_loss_f64(&net, &p64, &x64, &y64, rows, pen as f64, &weights);
        p64[i] = keep - h;
        let down = weighted_loss_f64(&net, &p64, &x64, &y64, rows, pen as f64, &weights);
        p64[i] = keep;
        let numeric = (up - down) / (2.0 * h);
        let analytic = ws.grads[i] as f64;
        let kind = kind_of(&net, i);
        assert!(
            (numeric - analytic).abs() <= 1e-3 * numeric.abs().max(analytic.abs()) + 1e-5,
            "{kind} parameter {i}: finite difference {numeric}, backward {analytic}"
        );
        if numeric.abs() > 1e-3 {
            kinds.insert(kind);
        }
    }
    // Every kind of parameter had a gradient large enough to be checked meaningfully.
    let expected = match head {
        VarianceHead::SoftBoundedLogVar => 8,
        VarianceHead::Softplus => 6,
    };
    assert_eq!(kinds.len(), expected, "{kinds:?}");
}

fn kind_of(net: &Mlp, i: usize) -> String {
    if let Some(b) = net.bounds_offset()
        && i >= b
    {
        return if i < b + net.output_dim() {
            "max log-variance".into()
        } else {
            "min log-variance".into()
        };
    }
    for (l, layer) in net.layers().iter().enumerate() {
        if i < layer.biases {
            return format!("layer {l} weight");
        }
        if i < layer.biases + layer.outputs {
            return format!("layer {l} bias");
        }
    }
    unreachable!()
}

#[test]
fn gradient_matches_finite_differences_with_soft_bounds() {
    check_gradient(VarianceHead::SoftBoundedLogVar);
}

#[test]
fn gradient_matches_finite_differences_with_softplus_std() {
    check_gradient(VarianceHead::Softplus);
}

#[test]
fn the_beta_nll_gradient_is_the_nll_weighted_by_the_variance_held_constant() {
    for head in [VarianceHead::SoftBoundedLogVar, VarianceHead::Softplus] {
        for beta in [0.5, 1.0] {
            check_weighted_gradient(head, beta);
        }
    }
}

/// The mean head by plain f64 loops, for the Jacobian test.
fn mean_f64(net: &Mlp, x: &[f64]) -> Vec<f64> {
    let p = net.params();
    let mut a = x.to_vec();
    for (l, layer) in net.layers().iter().enumerate() {
        let z: Vec<f64> = (0..layer.outputs)
            .map(|o| {
                let w = |i: usize| p[layer.weights + i * layer.outputs + o] as f64;
                p[layer.biases + o] as f64
                    + a.iter().enumerate().map(|(i, v)| v * w(i)).sum::<f64>()
            })
            .collect();
        a = if l + 1 < net.layers().len() {
            z.iter().map(|v| v / (1.0 + (-v).exp())).collect()
        } else {
            z
        };
    }
    a.truncate(net.output_dim());
    a
}

#[test]
fn mean_jacobian_matches_finite_differences() {
    let mut rng = StdRng::seed_from_u64(4);
    let mut net = Mlp::new(3, &[7, 5], 2, VarianceHead::default(), &mut rng).unwrap();
    let dense = net.dense_len();
    for p in &mut net.params_mut()[..dense] {
        *p += rng.random_range(-0.3f32..0.3);
    }
    let rows = 6;
    let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
    let mut ws = Workspace::new(&net, rows);
    let mut jac = vec![0.0f32; rows * 2 * 3];
    net.mean_jacobian(&x, rows, &mut ws, &mut jac);
    let h = 1e-5;
    for r in 0..rows {
        let row: Vec<f64> = x[r * 3..(r + 1) * 3].iter().map(|&v| v as f64).collect();
        for k in 0..3 {
            let (mut up, mut down) = (row.clone(), row.clone());
            up[k] += h;
            down[k] -= h;
            let (fu, fd) = (mean_f64(&net, &up), mean_f64(&net, &down));
            for j in 0..2 {
                let numeric = (fu[j] - fd[j]) / (2.0 * h);
                let analytic = jac[(r * 2 + j) * 3 + k] as f64;
                assert!(
                    (numeric - analytic).abs() < 1e-4 * (1.0 + numeric.abs()),
                    "row {r} ∂μ{j}/∂x{k}: {numeric} vs {analytic}"
                );
            }
        }
    }
}

#[test]
fn softplus_and_sigmoid_are_accurate() {
    let mut x = -30.0f32;
    while x < 30.0 {
        let exact = (x as f64).exp().ln_1p();
        let rel = (softplus(x) as f64 - exact).abs() / exact;
        assert!(rel < 1e-6, "softplus({x}): relative error {rel}");
        let exact = 1.0 / (1.0 + (-x as f64).exp());
        assert!((sigmoid(x) as f64 - exact).abs() < 1e-6 * exact + 1e-12);
        x += 0.0173;
    }
    assert_eq!(softplus(1e4), 1e4);
}

#[test]
fn adamw_moves_against_the_gradient_and_decays_weights() {
    let mut opt = AdamW::new(2);
    let mut p = [1.0f32, 1.0];
    opt.step(&mut p, &[1.0, 0.0], 0.1, 0.5, 1);
    // First Adam step is lr·sign(g); decay shrinks by lr·wd before it.
    assert!((p[0] - (0.95 - 0.1)).abs() < 1e-6, "{}", p[0]);
    assert_eq!(p[1], 1.0);
    assert_eq!(opt.steps(), 1);
}

#[test]
fn adamw_gives_the_bits_of_the_plain_per_parameter_loop() {
    let len = 37;
    let decay_len = 29;
    let grads: Vec<f32> = (0..len).map(|i| (i as f32 * 0.7).sin()).collect();
    let mut fast: Vec<f32> = (0..len).map(|i| (i as f32 * 0.3).cos()).collect();
    let mut plain = fast.clone();
    let (mut m, mut v) = (vec![0.0f32; len], vec![0.0f32; len]);
    let mut opt = AdamW::new(len);
    let (lr, wd) = (3e-3f32, 0.1f32);
    for t in 1..=5 {
        opt.step(&mut fast, &grads, lr, wd, decay_len);
        let c1 = 1.0 - AdamW::BETA1.powi(t);
        let c2 = 1.0 - AdamW::BETA2.powi(t);
        for i in 0..len {
            if i < decay_len {
                plain[i] *= 1.0 - lr * wd;
            }
            m[i] = AdamW::BETA1 * m[i] + (1.0 - AdamW::BETA1) * grads[i];
            v[i] = AdamW::BETA2 * v[i] + (1.0 - AdamW::BETA2) * grads[i] * grads[i];
            plain[i] -= lr / c1 * m[i] / (v[i].sqrt() / c2.sqrt() + AdamW::EPS);
        }
    }
    let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&fast), bits(&plain));
}

#[test]
fn the_variance_head_gives_each_row_the_scalar_formula() {
    let mut rng = StdRng::seed_from_u64(3);
    let (din, dout, rows) = (3, 5, 23);
    let mut net = Mlp::new(din, &[8], dout, VarianceHead::default(), &mut rng).unwrap();
    let b = net.bounds_offset().unwrap();
    // Bounds that differ per dimension, so a mis-repeated bound shows.
    for j in 0..dout {
        net.params_mut()[b + j] = 0.5 - 0.3 * j as f32;
        net.params_mut()[b + dout + j] = -8.0 + j as f32;
    }
    let x: Vec<f32> = (0..rows * din)
        .map(|i| (i as f32 * 0.9).sin() * 4.0)
        .collect();
    let mut ws = Workspace::new(&net, rows);
    net.forward(&x, rows, &mut ws, false);
    for r in 0..rows {
        for j in 0..dout {
            let raw = ws.head_raw[r * 2 * dout + dout + j];
            let (max, min) = (net.params()[b + j], net.params()[b + dout + j]);
            let upper = max - softplus(max - raw);
            let want = min + softplus(upper - min);
            assert_eq!(
                ws.logvar[r * dout + j].to_bits(),
                want.to_bits(),
                "row {r}, dim {j}"
            );
            assert_eq!(ws.mean[r * dout + j], ws.head_raw[r * 2 * dout + j]);
        }
    }
}

#[test]
fn training_steps_reduce_the_loss() {
    let mut rng = StdRng::seed_from_u64(1);
    let mut net = Mlp::new(1, &[16, 16], 1, VarianceHead::default(), &mut rng).unwrap();
    let rows = 32;
    let x: Vec<f32> = (0..rows).map(|i| i as f32 / 8.0 - 2.0).collect();
    let y: Vec<f32> = x.iter().map(|v| v.sin()).collect();
    let mut ws = Workspace::new(&net, rows);
    let mut opt = AdamW::new(net.params().len());
    let first = net.loss_and_grad(&x, &y, rows, 0.01, 0.0, &mut ws);
    let mut last = first;
    for _ in 0..300 {
        last = net.loss_and_grad(&x, &y, rows, 0.01, 0.0, &mut ws);
        let decay = net.dense_len();
        opt.step(net.params_mut(), &ws.grads, 1e-2, 1e-4, decay);
    }
    assert!(last < first - 1.0, "{first} → {last}");
    assert!(net.is_finite());
}

#[test]
fn bad_architectures_are_rejected() {
    let mut rng = StdRng::seed_from_u64(0);
    let head = VarianceHead::default();
    assert!(Mlp::new(0, &[4], 1, head, &mut rng).is_err());
    assert!(Mlp::new(2, &[], 1, head, &mut rng).is_err());
    assert!(Mlp::new(2, &[4, 0], 1, head, &mut rng).is_err());
}

#[test]
fn each_weight_init_draws_its_variance_per_layer_and_zero_biases() {
    let mut rng = StdRng::seed_from_u64(3);
    for init in [WeightInit::HeUniform, WeightInit::LecunNormal] {
        let net =
            Mlp::with_init(4, &[256, 256], 3, VarianceHead::Softplus, init, &mut rng).unwrap();
        let last = net.layers().len() - 1;
        for (l, layer) in net.layers().iter().enumerate() {
            let w = &net.params()[layer.weights..layer.biases];
            let n = w.len() as f64;
            let var = w.iter().map(|&v| (v as f64).powi(2)).sum::<f64>() / n;
            let fan_in = layer.inputs as f64;
            let expected = match init {
                WeightInit::HeUniform if l == last => 2.0 / (fan_in + layer.outputs as f64),
                WeightInit::HeUniform => 2.0 / fan_in,
                WeightInit::LecunNormal => 1.0 / fan_in,
            };
            // The sample variance of n draws is within a few standard errors of its
            // expectation (a uniform's or truncated normal's kurtosis is below 3).
            let tolerance = 4.0 * expected * (2.0 / n).sqrt() + 1e-12;
            assert!(
                (var - expected).abs() <= tolerance,
                "{init:?} layer {l}: variance {var} against {expected} ± {tolerance}"
            );
            if init == WeightInit::LecunNormal {
                let bound = 2.0 * (1.0 / fan_in).sqrt() / TRUNCATED_STD as f64;
                assert!(w.iter().all(|&v| (v as f64).abs() <= bound * (1.0 + 1e-6)));
            }
            let b = &net.params()[layer.biases..layer.biases + layer.outputs];
            assert!(b.iter().all(|&v| v == 0.0));
        }
    }
}
