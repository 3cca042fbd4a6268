//! The policy-search policies run on the RL nets' layer: the same actions, bit for bit, as
//! their former hand-written forward pass, and the parameter layout of a [`Net`].

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_rl::net::{Activation, Net, Tape};
use rfx_rl::robust::PolicyKind;

/// The policies' forward pass as it was written before they shared the nets' layer: the
/// reference the shared one must match to the bit.
fn reference_act(kind: PolicyKind, params: &[f64], ds: usize, obs: &[f64], out: &mut [f64]) {
    let da = out.len();
    match kind {
        PolicyKind::Linear => {
            let (w, b) = params.split_at(da * ds);
            for (i, o) in out.iter_mut().enumerate() {
                let z: f64 = w[i * ds..(i + 1) * ds]
                    .iter()
                    .zip(obs)
                    .map(|(w, s)| w * s)
                    .sum();
                *o = (z + b[i]).clamp(-1.0, 1.0);
            }
        }
        PolicyKind::Mlp { hidden } => {
            let (w1, rest) = params.split_at(hidden * ds);
            let (b1, rest) = rest.split_at(hidden);
            let (w2, b2) = rest.split_at(da * hidden);
            let h: Vec<f64> = (0..hidden)
                .map(|k| {
                    let z: f64 = w1[k * ds..(k + 1) * ds]
                        .iter()
                        .zip(obs)
                        .map(|(w, s)| w * s)
                        .sum();
                    (z + b1[k]).tanh()
                })
                .collect();
            for (i, o) in out.iter_mut().enumerate() {
                let z: f64 = w2[i * hidden..(i + 1) * hidden]
                    .iter()
                    .zip(&h)
                    .map(|(w, x)| w * x)
                    .sum();
                *o = (z + b2[i]).tanh();
            }
        }
    }
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn policy_actions_keep_the_bits_of_the_former_forward_pass() {
    let mut rng = StdRng::seed_from_u64(0x5eed);
    let kinds = [
        PolicyKind::Linear,
        PolicyKind::Mlp { hidden: 1 },
        PolicyKind::Mlp { hidden: 8 },
        PolicyKind::Mlp { hidden: 32 },
    ];
    for kind in kinds {
        for (ds, da) in [(1, 1), (4, 1), (5, 2), (3, 3)] {
            let n = kind.params(ds, da).unwrap();
            for scale in [0.1, 1.0, 30.0] {
                let params: Vec<f64> = (0..n)
                    .map(|_| scale * rng.random_range(-1.0..1.0))
                    .collect();
                let obs: Vec<f64> = (0..ds).map(|_| rng.random_range(-3.0..3.0)).collect();
                let (mut got, mut want) = (vec![0.0; da], vec![0.0; da]);
                kind.act(&params, ds, &obs, &mut got).unwrap();
                reference_act(kind, &params, ds, &obs, &mut want);
                assert_eq!(bits(&got), bits(&want), "{kind:?} {ds}×{da} scale {scale}");
            }
        }
    }
    // Pinned from the former pass: an MLP of 2 hidden units on 2 observations.
    let params = [0.5, -0.25, 1.0, 0.75, 0.125, -0.5, 2.0, -1.5, 0.25];
    let mut action = [0.0];
    PolicyKind::Mlp { hidden: 2 }
        .act(&params, 2, &[0.3, -0.7], &mut action)
        .unwrap();
    let mut want = [0.0];
    reference_act(
        PolicyKind::Mlp { hidden: 2 },
        &params,
        2,
        &[0.3, -0.7],
        &mut want,
    );
    assert_eq!(action[0].to_bits(), want[0].to_bits());
    assert_eq!(action[0].to_bits(), PINNED_MLP_ACTION);
}

/// The former pass's action for the pinned MLP above, as bits (0.9656706005550987).
const PINNED_MLP_ACTION: u64 = 4_606_873_207_058_921_587;

#[test]
fn an_mlp_policy_is_a_tanh_net_with_a_tanh_on_its_output() {
    let (ds, hidden, da) = (4, 16, 2);
    let net = Net::new(&[ds, hidden, da], Activation::Tanh, 11).unwrap();
    let kind = PolicyKind::Mlp { hidden };
    assert_eq!(kind.params(ds, da).unwrap(), net.param_count());
    let obs = [0.3, -1.2, 0.05, 2.0];
    let mut tape = Tape::default();
    let z = net.forward(&obs, 1, &mut tape).unwrap();
    let mut action = [0.0; 2];
    kind.act(net.params(), ds, &obs, &mut action).unwrap();
    let want: Vec<f64> = z.iter().map(|z| z.tanh()).collect();
    assert_eq!(bits(&action), bits(&want));
}
