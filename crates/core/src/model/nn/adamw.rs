//! AdamW over a network's flat parameter vector.

/// AdamW (Loshchilov & Hutter): Adam with weight decay decoupled from the gradient, as
/// PyTorch's `torch.optim.AdamW` (β = (0.9, 0.999), ε = 1e-8).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamW {
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

impl AdamW {
    pub(super) const BETA1: f32 = 0.9;
    pub(super) const BETA2: f32 = 0.999;
    pub(super) const EPS: f32 = 1e-8;

    /// Zero moments for `len` parameters.
    pub fn new(len: usize) -> Self {
        AdamW {
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update of `params` by `grads`; weight decay applies to `params[..decay_len]` only
    /// (the learned bounds are not shrunk towards zero).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], lr: f32, wd: f32, decay_len: usize) {
        self.t += 1;
        let t = self.t.min(i32::MAX as u64) as i32;
        let c1 = 1.0 - Self::BETA1.powi(t);
        let c2 = 1.0 - Self::BETA2.powi(t);
        let step = lr / c1;
        let c2_sqrt = c2.sqrt();
        pulp::Arch::new().dispatch(AdamWUpdate {
            params,
            grads,
            m: &mut self.m,
            v: &mut self.v,
            decay_len,
            decay: 1.0 - lr * wd,
            moments: (step, c2_sqrt),
        });
    }
}

/// AdamW's update: `params[..decay_len]` multiplied by `decay` first, then the Adam step
/// on every parameter; `moments` = (`lr / (1 − β₁ᵗ)`, `√(1 − β₂ᵗ)`). Two ranges without a
/// per-parameter branch, so that both loops vectorise. A [`pulp::WithSimd`] for the reason given
/// at `SoftBounds` (in `activation`).
struct AdamWUpdate<'a> {
    params: &'a mut [f32],
    grads: &'a [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
    decay_len: usize,
    decay: f32,
    moments: (f32, f32),
}

impl pulp::WithSimd for AdamWUpdate<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let at = self.decay_len.min(self.params.len());
        let (p_decay, p_rest) = self.params.split_at_mut(at);
        let (g_decay, g_rest) = self.grads.split_at(at.min(self.grads.len()));
        let (m_decay, m_rest) = self.m.split_at_mut(at.min(self.m.len()));
        let (v_decay, v_rest) = self.v.split_at_mut(at.min(self.v.len()));
        adamw_range(p_decay, g_decay, m_decay, v_decay, self.decay, self.moments);
        // `p · 1` is exact: the parameters past `decay_len` are not decayed.
        adamw_range(p_rest, g_rest, m_rest, v_rest, 1.0, self.moments);
    }
}

#[inline(always)]
fn adamw_range(
    params: &mut [f32],
    grads: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    decay: f32,
    (step, c2_sqrt): (f32, f32),
) {
    for (((p, g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
        *p *= decay;
        *m = AdamW::BETA1 * *m + (1.0 - AdamW::BETA1) * g;
        *v = AdamW::BETA2 * *v + (1.0 - AdamW::BETA2) * g * g;
        *p -= step * *m / (v.sqrt() / c2_sqrt + AdamW::EPS);
    }
}
