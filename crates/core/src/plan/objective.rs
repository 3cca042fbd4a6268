//! The exploration strategies and what a rollout accumulates (information gain or a task).

use crate::model::Prediction;
use crate::task::Task;

crate::name_enum! {
    /// How actions (and hallucinated noise η) are chosen. [`Strategy::ALL`] is the order
    /// tables list them in.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum Strategy as "strategy" {
        /// Optimistic active exploration: actions and η optimised jointly for information gain.
        Opax => "opax",
        /// Optimistic random exploration: η drawn uniformly per candidate and step, never
        /// optimised.
        Orx => "orx",
        /// Information gain on the mean model (η = 0).
        Mean => "mean",
        /// PETS-style: each candidate follows a random ensemble member per step (TS-1);
        /// information gain from the members' disagreement.
        Pets => "pets",
        /// Uniform random actions, no planning.
        Random => "random",
        /// H-UCRL: a task's reward with actions and η optimised jointly (optimism for a task;
        /// the explorer's `exploration_task` names it).
        Hucrl => "hucrl",
    }
}

impl Strategy {
    /// `true` when η is part of the optimised sequence.
    pub fn optimises_eta(self) -> bool {
        matches!(self, Strategy::Opax | Strategy::Hucrl)
    }

    /// `true` when each candidate follows the model's members (PETS), which needs a model with
    /// at least two.
    pub fn samples_members(self) -> bool {
        self == Strategy::Pets
    }

    /// `true` when the strategy plans a task's reward rather than a reward-free objective.
    pub fn plans_task(self) -> bool {
        self == Strategy::Hucrl
    }
}

crate::name_enum! {
    /// The reward-free objective an exploring rollout sums over its steps.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub enum ExplorationReward as "exploration reward" {
        /// The information-gain bound `Σ_j ½ log(1 + σ_ep,j² / max(σ_al,j, floor)²)`: every
        /// output counts by its epistemic std relative to its noise.
        #[default]
        InformationGain => "information-gain" | "log",
        /// `Σ_j σ_ep,j²` in the targets' raw units, the reference implementation's default:
        /// large absolute uncertainty counts most, whatever the noise, which is what the
        /// raw-unit uncertainty metric measures.
        Variance => "variance" | "sigma2",
    }
}

impl ExplorationReward {
    /// The reward of row `row` of a prediction (`floor` bounds σ_al below in the
    /// information gain; `cap`, when given, bounds each output's σ_ep above).
    pub fn of(self, p: &Prediction, row: usize, floor: f64, cap: Option<&[f64]>) -> f64 {
        let d = p.dim();
        let ep = &p.epistemic_std[row * d..(row + 1) * d];
        let capped = |j: usize, e: f64| cap.map_or(e, |c| e.min(c[j]));
        match self {
            ExplorationReward::InformationGain => {
                let al = &p.aleatoric_std[row * d..(row + 1) * d];
                ep.iter()
                    .zip(al)
                    .enumerate()
                    .map(|(j, (e, a))| gain_term(capped(j, *e), *a, floor))
                    .sum()
            }
            ExplorationReward::Variance => ep
                .iter()
                .enumerate()
                .map(|(j, e)| {
                    let e = capped(j, *e);
                    e * e
                })
                .sum(),
        }
    }
}

/// The information-gain reward of row `row` of a prediction:
/// `Σ_j ½ log(1 + σ_ep,j² / max(σ_al,j, floor)²)`.
pub fn information_gain(p: &Prediction, row: usize, floor: f64) -> f64 {
    let d = p.dim();
    let ep = &p.epistemic_std[row * d..(row + 1) * d];
    let al = &p.aleatoric_std[row * d..(row + 1) * d];
    ep.iter()
        .zip(al)
        .map(|(e, a)| gain_term(*e, *a, floor))
        .sum()
}

/// One output's `½ log(1 + σ_ep² / max(σ_al, floor)²)`.
fn gain_term(e: f64, a: f64, floor: f64) -> f64 {
    let a = a.max(floor);
    0.5 * (1.0 + (e * e) / (a * a)).ln()
}

/// What a rollout accumulates.
#[derive(Clone, Copy)]
pub enum Objective<'a> {
    /// The reward-free objective, [`MpcConfig::reward`](super::MpcConfig::reward)
    /// (exploration).
    InformationGain,
    /// A task's reward (H-UCRL and zero-shot control).
    Task(&'a dyn Task),
}
