//! The settings of the ensemble, with their checks and memory footprint.

use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::model::nn::{VarianceHead, WeightInit};

/// How each member's training set is drawn from the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Bootstrap {
    /// Every member trains on all rows; diversity comes from initialisation and batch order.
    None,
    /// Every row is repeated a Poisson(1) number of times (the online bootstrap).
    Poisson,
    /// `n` rows drawn with replacement (PETS).
    #[default]
    Resample,
}

/// Options of [`Ensemble`]. The defaults are the PETS variant of the reference
/// implementation's ensemble, sized as the benchmark network (`4 → 200 → 200 → 200 → 6` for the cart-pole).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnsembleConfig {
    /// Number of members `K` (default 5, as PETS).
    pub members: usize,
    /// Widths of the swish hidden layers (default `[200, 200, 200]`, as PETS).
    pub hidden: Vec<usize>,
    /// AdamW learning rate (default 1e-3, as PETS; the reference uses 5e-4 with 7 members).
    pub learning_rate: f64,
    /// Decoupled weight decay of AdamW (default 1e-4, as the reference).
    pub weight_decay: f64,
    /// Minibatch size (default 64, as the reference).
    pub batch_size: usize,
    /// Passes over each member's training set per fit (default 50, as the reference).
    pub epochs: usize,
    /// Cap on gradient steps per member per fit (default 5000, as the reference).
    pub max_steps: usize,
    /// How members resample the data (default [`Bootstrap::Resample`], PETS).
    pub bootstrap: Bootstrap,
    /// Fraction of rows held out (the same rows for every member) to stop each member early
    /// and keep its best weights; 0 (the default) trains on everything for `epochs`. Ignored
    /// when it would leave either part empty.
    pub validation_fraction: f64,
    /// Epochs without a better held-out loss before a member stops (default 5).
    pub patience: usize,
    /// How the network parameterises the variance (default soft-bounded log-variance, PETS).
    pub variance: VarianceHead,
    /// How each member's weights are drawn (default He-uniform; the reference's networks
    /// are LeCun-normal).
    pub init: WeightInit,
    /// Weight of `Σ max − Σ min` of the learned log-variance bounds (default 0.01, PETS).
    pub logvar_penalty: f64,
    /// β of the β-NLL loss (Seitzer et al., 2022; default 0, the plain Gaussian NLL): each
    /// point's gradient is weighted by its predicted variance to the power β. The plain NLL
    /// lets a network call the points it fits worst noise (a joint-limit impact, a contact)
    /// and stop fitting their mean; β = 1 fits the mean as squared error does, while σ_al is
    /// still learned. In [0, 1].
    pub nll_beta: f64,
    /// Continue from the current weights when refitting (default `true`).
    pub warm_start: bool,
    /// Seed of initialisation, bootstrap, batch order and validation split (an explorer
    /// mixes it with the run's seed: [`ModelSpec::for_run`](crate::model::ModelSpec::for_run)).
    pub seed: u64,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        EnsembleConfig {
            members: 5,
            hidden: vec![200, 200, 200],
            learning_rate: 1e-3,
            weight_decay: 1e-4,
            batch_size: 64,
            epochs: 50,
            max_steps: 5000,
            bootstrap: Bootstrap::default(),
            validation_fraction: 0.0,
            patience: 5,
            variance: VarianceHead::default(),
            init: WeightInit::default(),
            logvar_penalty: 0.01,
            nll_beta: 0.0,
            warm_start: true,
            seed: 0,
        }
    }
}

impl EnsembleConfig {
    /// Checks every option; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        if self.members == 0 {
            return Err(Error::invalid("members", self.members, "at least 1"));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(Error::invalid(
                "hidden",
                format!("{:?}", self.hidden),
                "at least one hidden layer, every width at least 1",
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(Error::invalid(
                "learning_rate",
                self.learning_rate,
                "a finite number > 0",
            ));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(Error::invalid(
                "weight_decay",
                self.weight_decay,
                "a finite number >= 0",
            ));
        }
        // AdamW scales the weights by 1 − lr·wd per step: the pair is at fault, not one of them.
        if self.learning_rate * self.weight_decay >= 1.0 {
            return Err(Error::invalid(
                "learning_rate · weight_decay",
                format!(
                    "{} · {} = {}",
                    self.learning_rate,
                    self.weight_decay,
                    self.learning_rate * self.weight_decay
                ),
                "a product < 1 (AdamW's decay multiplies the weights by 1 − learning_rate · weight_decay)",
            ));
        }
        for (name, value) in [
            ("batch_size", self.batch_size),
            ("epochs", self.epochs),
            ("max_steps", self.max_steps),
            ("patience", self.patience),
        ] {
            if value == 0 {
                return Err(Error::invalid(name, value, "at least 1"));
            }
        }
        if !(self.validation_fraction.is_finite() && (0.0..1.0).contains(&self.validation_fraction))
        {
            return Err(Error::invalid(
                "validation_fraction",
                self.validation_fraction,
                "a number in [0, 1)",
            ));
        }
        if !(self.logvar_penalty.is_finite() && self.logvar_penalty >= 0.0) {
            return Err(Error::invalid(
                "logvar_penalty",
                self.logvar_penalty,
                "a finite number >= 0",
            ));
        }
        if !(self.nll_beta.is_finite() && (0.0..=1.0).contains(&self.nll_beta)) {
            return Err(Error::invalid(
                "nll_beta",
                self.nll_beta,
                "a number in [0, 1] (0: the plain NLL, 1: the mean fitted as squared error)",
            ));
        }
        Ok(())
    }

    /// Parameters of one member for `din` inputs and `dout` outputs (the layout of
    /// [`Mlp::new`]), `None` when the count overflows.
    pub fn member_parameters(&self, din: usize, dout: usize) -> Option<u64> {
        let out = 2 * dout as u64;
        let widths = std::iter::once(din as u64)
            .chain(self.hidden.iter().map(|&h| h as u64))
            .chain(std::iter::once(out));
        let mut total = 0u64;
        let mut previous: Option<u64> = None;
        for w in widths {
            if let Some(p) = previous {
                total = total.checked_add(p.checked_mul(w)?.checked_add(w)?)?;
            }
            previous = Some(w);
        }
        match self.variance {
            VarianceHead::SoftBoundedLogVar => total.checked_add(out),
            VarianceHead::Softplus => Some(total),
        }
    }

    /// A lower bound of the memory a fit on `rows` rows of `din` inputs and `dout` outputs
    /// holds: every member's weights with AdamW's two moments, one member's gradient, and the
    /// training data as `f32` with its row order.
    pub fn footprint(&self, rows: usize, din: usize, dout: usize) -> Footprint {
        let mut f = Footprint::default();
        let hidden = format!("hidden = {:?}", self.hidden);
        match self
            .member_parameters(din, dout)
            .and_then(|p| usize::try_from(p).ok())
        {
            Some(p) => {
                f.add(Need::count(
                    &format!("ensemble members × parameters per member ({hidden})"),
                    &[self.members, p],
                    "parameters (f32 weights and two AdamW moments)",
                    12,
                ));
                f.add(Need::count(
                    &format!("ensemble gradient ({hidden})"),
                    &[p],
                    "parameters",
                    4,
                ));
            }
            None => {
                f.add(Need::bytes(
                    format!(
                        "ensemble parameters per member ({hidden}, {din} inputs, {dout} outputs)"
                    ),
                    None,
                ));
            }
        }
        let row = (din + dout) * 4 + 8;
        f.add(Need::count("ensemble training rows", &[rows], "rows", row));
        f
    }
}
