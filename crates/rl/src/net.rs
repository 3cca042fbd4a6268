//! A small multilayer perceptron with a hand-written backward pass, for policies and critics.
//!
//! The ensemble's [`rfx_core::model::nn::Mlp`] is specialised to its Gaussian regression head;
//! reinforcement learning needs the gradient of an arbitrary scalar loss with respect to the
//! parameters (the PPO surrogate, the value loss) and with respect to the *inputs* (the
//! state-adversarial regulariser and the critic attack search over perturbed observations).
//! So [`Net::backward`] takes `∂L/∂output` and returns both.
//!
//! Hidden layers apply the activation, the last layer is linear. Parameters are one flat
//! `f64` vector, layer by layer: the weights `W` (`out × in`, row-major), then the bias.
//! Everything is sequential, in a fixed order: callers parallelise over environments or
//! minibatches, so the bits never depend on the thread count.
//!
//! # Example
//! ```
//! use rfx_rl::net::{Activation, Net, Tape};
//!
//! let net = Net::new(&[3, 16, 2], Activation::Tanh, 7)?;
//! let mut tape = Tape::default();
//! let x = [0.1, -0.2, 0.3, 1.0, 0.0, -1.0]; // two rows of three inputs
//! let y = net.forward(&x, 2, &mut tape)?.to_vec();
//! assert_eq!(y.len(), 4);
//! // The gradient of L = Σ outputs.
//! let mut grad_params = vec![0.0; net.param_count()];
//! let mut grad_input = vec![0.0; x.len()];
//! net.backward(&tape, &[1.0; 4], &mut grad_params, Some(&mut grad_input))?;
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use rfx_core::error::{Error, Result, check_all_finite, check_finite};

/// The hidden layers' nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Activation {
    /// `tanh(z)`, the usual choice for PPO's small networks.
    Tanh,
    /// `max(z, 0)`.
    Relu,
}

impl Activation {
    fn apply(self, z: f64) -> f64 {
        match self {
            Activation::Tanh => z.tanh(),
            Activation::Relu => z.max(0.0),
        }
    }

    /// The derivative, from the activation's output `a` (both have closed forms in it).
    fn derivative_from_output(self, a: f64) -> f64 {
        match self {
            Activation::Tanh => 1.0 - a * a,
            Activation::Relu => {
                if a > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// Layer sizes `[input, hidden…, output]`, activation and flat parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Net {
    sizes: Vec<usize>,
    activation: Activation,
    params: Vec<f64>,
}

/// What a forward pass keeps for its backward pass: every layer's output for the batch.
#[derive(Debug, Clone, Default)]
pub struct Tape {
    rows: usize,
    /// `layers[0]` is the input, `layers[l]` the output of layer `l` (after its activation,
    /// except the last, linear one).
    layers: Vec<Vec<f64>>,
}

impl Tape {
    /// Rows of the last forward pass.
    pub fn rows(&self) -> usize {
        self.rows
    }
}

impl Net {
    /// A network with the given layer sizes (at least an input and an output size, none 0).
    /// Weights are drawn uniformly in ±√(6 / (in + out)) (Glorot) from `seed`, biases are 0;
    /// the last layer's weights are scaled by 0.01, so that a new policy starts near its
    /// mean action and a new critic near 0.
    pub fn new(sizes: &[usize], activation: Activation, seed: u64) -> Result<Net> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(Error::InvalidOption {
                name: "network layer sizes".into(),
                value: format!("{sizes:?}"),
                expected: "an input size, any hidden sizes and an output size, none of them 0"
                    .into(),
            });
        }
        let count = sizes.windows(2).try_fold(0usize, |acc, w| {
            w[0].checked_mul(w[1])
                .and_then(|weights| weights.checked_add(w[1]))
                .and_then(|layer| acc.checked_add(layer))
        });
        let count = count.ok_or_else(|| Error::InvalidOption {
            name: "network layer sizes".into(),
            value: format!("{sizes:?}"),
            expected: "a parameter count that fits in memory".into(),
        })?;
        rfx_core::memory::Need::count("network parameters", &[count], "values", 8).check()?;
        let mut rng = StdRng::seed_from_u64(seed);
        let mut params = Vec::with_capacity(count);
        let last = sizes.len() - 2;
        for (l, w) in sizes.windows(2).enumerate() {
            let (fan_in, fan_out) = (w[0], w[1]);
            let limit = (6.0 / (fan_in + fan_out) as f64).sqrt();
            let scale = if l == last { 0.01 } else { 1.0 };
            params.extend((0..fan_in * fan_out).map(|_| scale * rng.random_range(-limit..limit)));
            params.extend(std::iter::repeat_n(0.0, fan_out));
        }
        Ok(Net {
            sizes: sizes.to_vec(),
            activation,
            params,
        })
    }

    /// Inputs per row.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Outputs per row.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Layer sizes, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The hidden layers' activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Number of parameters.
    pub fn param_count(&self) -> usize {
        self.params.len()
    }

    /// The flat parameters.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The flat parameters, for an optimiser step.
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// The outputs (`rows × output_dim`, row-major) for `rows` inputs, recording on `tape`
    /// what [`Net::backward`] needs.
    pub fn forward<'t>(&self, x: &[f64], rows: usize, tape: &'t mut Tape) -> Result<&'t [f64]> {
        let expected = rows
            .checked_mul(self.input_dim())
            .ok_or_else(|| Error::InvalidOption {
                name: "rows of the network input".into(),
                value: rows.to_string(),
                expected: "a batch whose size fits in memory".into(),
            })?;
        check_finite("network input (rows × input size)", x, expected)?;
        let layers = self.sizes.len();
        tape.rows = rows;
        tape.layers.resize_with(layers, Vec::new);
        tape.layers[0].clear();
        tape.layers[0].extend_from_slice(x);
        let mut offset = 0;
        for l in 1..layers {
            let (fan_in, fan_out) = (self.sizes[l - 1], self.sizes[l]);
            let weights = &self.params[offset..offset + fan_in * fan_out];
            let bias = &self.params[offset + fan_in * fan_out..offset + fan_in * fan_out + fan_out];
            offset += fan_in * fan_out + fan_out;
            let (done, rest) = tape.layers.split_at_mut(l);
            let input = &done[l - 1];
            let output = &mut rest[0];
            output.clear();
            output.resize(rows * fan_out, 0.0);
            let hidden = l + 1 < layers;
            dense(weights, bias, fan_in, input, output, |z| {
                if hidden { self.activation.apply(z) } else { z }
            });
        }
        let out = &tape.layers[layers - 1];
        check_all_finite("network output", out)?;
        Ok(out)
    }

    /// Adds to `grad_params` the gradient of a loss whose gradient with respect to the last
    /// forward pass's outputs is `grad_output` (same shape as the outputs); writes the
    /// gradient with respect to the inputs into `grad_input` when one is given.
    pub fn backward(
        &self,
        tape: &Tape,
        grad_output: &[f64],
        grad_params: &mut [f64],
        grad_input: Option<&mut [f64]>,
    ) -> Result<()> {
        self.backprop(tape, grad_output, Some(grad_params), grad_input)
    }

    /// Writes into `grad_input` the gradient with respect to the inputs of a loss whose
    /// gradient with respect to the last forward pass's outputs is `grad_output`, without
    /// the parameter gradient (attacks and PGD need only this, at about half the work).
    pub fn input_gradient(
        &self,
        tape: &Tape,
        grad_output: &[f64],
        grad_input: &mut [f64],
    ) -> Result<()> {
        self.backprop(tape, grad_output, None, Some(grad_input))
    }

    fn backprop(
        &self,
        tape: &Tape,
        grad_output: &[f64],
        mut grad_params: Option<&mut [f64]>,
        grad_input: Option<&mut [f64]>,
    ) -> Result<()> {
        let layers = self.sizes.len();
        if tape.layers.len() != layers || tape.layers[0].len() != tape.rows * self.input_dim() {
            return Err(Error::InvalidOption {
                name: "network tape".into(),
                value: format!("{} layers of {} rows", tape.layers.len(), tape.rows),
                expected: format!(
                    "the tape of a forward pass of this {:?} network",
                    self.sizes
                ),
            });
        }
        let rows = tape.rows;
        for (what, expected, got) in [
            (
                "gradient with respect to the outputs",
                rows * self.output_dim(),
                grad_output.len(),
            ),
            (
                "parameter gradient buffer",
                self.params.len(),
                grad_params
                    .as_deref()
                    .map_or(self.params.len(), <[f64]>::len),
            ),
        ] {
            if got != expected {
                return Err(Error::Dimension {
                    what,
                    expected,
                    got,
                });
            }
        }
        if let Some(g) = &grad_input
            && g.len() != rows * self.input_dim()
        {
            return Err(Error::Dimension {
                what: "input gradient buffer",
                expected: rows * self.input_dim(),
                got: g.len(),
            });
        }
        check_all_finite("gradient with respect to the outputs", grad_output)?;
        // `delta` holds ∂L/∂z of the current layer's pre-activations, rows × fan_out.
        let mut delta = grad_output.to_vec();
        let mut offset = self.params.len();
        let mut grad_input = grad_input;
        for l in (1..layers).rev() {
            let (fan_in, fan_out) = (self.sizes[l - 1], self.sizes[l]);
            offset -= fan_in * fan_out + fan_out;
            let weights = &self.params[offset..offset + fan_in * fan_out];
            let input = &tape.layers[l - 1];
            if let Some(grad_params) = grad_params.as_deref_mut() {
                let (g_weights, g_bias) = grad_params[offset..offset + fan_in * fan_out + fan_out]
                    .split_at_mut(fan_in * fan_out);
                for (d_row, x_row) in delta.chunks_exact(fan_out).zip(input.chunks_exact(fan_in)) {
                    for ((d, g_row), gb) in d_row
                        .iter()
                        .zip(g_weights.chunks_exact_mut(fan_in))
                        .zip(g_bias.iter_mut())
                    {
                        *gb += d;
                        for (g, x) in g_row.iter_mut().zip(x_row) {
                            *g += d * x;
                        }
                    }
                }
            }
            if l == 1 && grad_input.is_none() {
                break;
            }
            // ∂L/∂(layer input) = Wᵀ δ, then through the previous layer's activation.
            let mut below = vec![0.0; rows * fan_in];
            for (d_row, b_row) in delta
                .chunks_exact(fan_out)
                .zip(below.chunks_exact_mut(fan_in))
            {
                for (d, w_row) in d_row.iter().zip(weights.chunks_exact(fan_in)) {
                    for (b, w) in b_row.iter_mut().zip(w_row) {
                        *b += d * w;
                    }
                }
            }
            if l > 1 {
                for (b, a) in below.iter_mut().zip(input) {
                    *b *= self.activation.derivative_from_output(*a);
                }
                delta = below;
            } else if let Some(g) = grad_input.as_deref_mut() {
                g.copy_from_slice(&below);
                check_all_finite("input gradient", g)?;
            }
        }
        if let Some(grad_params) = grad_params {
            check_all_finite("parameter gradient", grad_params)?;
        }
        Ok(())
    }
}

/// One dense layer over a batch of rows: each output is `f(b + w · x)`, with `w` its row of
/// `weights` (`bias.len() × fan_in`, row-major) and the products summed in input order.
/// [`Net::forward`] and the policy-search policies ([`crate::robust::PolicyKind`]) both run
/// their layers through it, so the same parameters give the same bits in either.
pub(crate) fn dense(
    weights: &[f64],
    bias: &[f64],
    fan_in: usize,
    input: &[f64],
    output: &mut [f64],
    f: impl Fn(f64) -> f64,
) {
    for (x_row, y_row) in input
        .chunks_exact(fan_in)
        .zip(output.chunks_exact_mut(bias.len()))
    {
        for ((y, w_row), b) in y_row.iter_mut().zip(weights.chunks_exact(fan_in)).zip(bias) {
            *y = f(b + w_row.iter().zip(x_row).map(|(w, x)| w * x).sum::<f64>());
        }
    }
}
