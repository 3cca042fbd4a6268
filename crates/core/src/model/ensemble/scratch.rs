//! The prediction buffers of the ensemble: per-chunk scratch and the pool that keeps it.

use super::PREDICT_CHUNK;
use crate::data::Standardizer;
use crate::model::nn::{Mlp, Workspace};

/// Prediction buffers kept between calls: a planner predicts a few hundred rows a hundred
/// times per step, and fresh megabyte-sized buffers each time cost page faults and zeroing
/// (≈ 14 % of an MPC step). Buffers are per chunk and fully overwritten before they are
/// read, so reuse cannot change a result.
#[derive(Default)]
pub(super) struct ScratchPool(std::sync::Mutex<Vec<Scratch>>);

impl ScratchPool {
    pub(super) fn take(&self, net: &Mlp, members: usize) -> Scratch {
        let reused = self.0.lock().ok().and_then(|mut pool| pool.pop());
        match reused {
            Some(s) if s.fits(net, members) => s,
            _ => Scratch::new(net, members, PREDICT_CHUNK),
        }
    }

    pub(super) fn give(&self, scratch: Scratch) {
        if let Ok(mut pool) = self.0.lock() {
            pool.push(scratch);
        }
    }

    pub(super) fn clear(&self) {
        if let Ok(mut pool) = self.0.lock() {
            pool.clear();
        }
    }
}

impl Clone for ScratchPool {
    fn clone(&self) -> Self {
        ScratchPool::default()
    }
}

impl PartialEq for ScratchPool {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for ScratchPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ScratchPool")
    }
}

/// A pooled [`Scratch`] that goes back to its pool when dropped.
pub(super) struct Pooled<'a> {
    pub(super) pool: &'a ScratchPool,
    pub(super) scratch: Option<Scratch>,
}

impl Drop for Pooled<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.pool.give(s);
        }
    }
}

/// Workspaces per member in a prediction's scratch: one per half of a chunk's rows.
pub(super) const HALVES: usize = 2;
/// A chunk splits its rows in halves across members' tasks from this many rows a half.
pub(super) const MIN_HALF_ROWS: usize = 16;

/// Per-task buffers for prediction, sized for one chunk.
pub(super) struct Scratch {
    pub(super) x: Vec<f32>,
    /// One workspace; [`HALVES`] per member once the scratch has served a call whose members
    /// run side by side.
    pub(super) ws: Vec<Workspace>,
    pub(super) stride: usize,
    /// Per member, its means and its aleatoric variances (`stride` each).
    pub(super) means: Vec<f64>,
    pub(super) variances: Vec<f64>,
}

impl Scratch {
    pub(super) fn new(net: &Mlp, members: usize, rows: usize) -> Self {
        let chunk = rows.clamp(1, PREDICT_CHUNK);
        let stride = chunk * net.output_dim();
        Scratch {
            x: vec![0.0; chunk * net.input_dim()],
            ws: vec![Workspace::new(net, chunk)],
            stride,
            means: vec![0.0; members * stride],
            variances: vec![0.0; members * stride],
        }
    }

    /// Whether this buffer serves `members` copies of `net`'s shape.
    pub(super) fn fits(&self, net: &Mlp, members: usize) -> bool {
        !self.ws.is_empty()
            && self.ws.iter().all(|ws| ws.fits(net, PREDICT_CHUNK))
            && self.x.len() == PREDICT_CHUNK * net.input_dim()
            && self.stride == PREDICT_CHUNK * net.output_dim()
            && self.means.len() == members * self.stride
    }

    pub(super) fn normalise(&mut self, norm: &Standardizer, x: &[f64]) {
        let d = norm.dim();
        for (row, dst) in x.chunks_exact(d).zip(self.x.chunks_exact_mut(d)) {
            for (((v, out), m), s) in row.iter().zip(dst).zip(norm.mean()).zip(norm.scale()) {
                *out = ((v - m) / s) as f32;
            }
        }
    }
}
