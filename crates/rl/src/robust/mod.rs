//! Robustness: policies that stay good when the world differs from the one they were
//! trained on. [`search()`] finds parametric policies by derivative-free search with a robust
//! objective; [`eval`] measures how a policy holds up against other parameters
//! ([`parameter_sweep`]), an adversary searched for against it ([`worst_case`]) and
//! observation noise ([`robustness_ratios`]).

pub mod eval;
pub mod learned;
pub mod policy;
pub mod search;

pub use eval::{
    DisturbableFactory, Evaluation, ScaledFactory, SweepPoint, WorstCase, evaluate,
    parameter_sweep, random_policy_std, robustness_ratios, worst_case,
};
pub use learned::{ModelSearchConfig, RobustPolicy, Round, search_on_model};
pub use policy::PolicyKind;
pub use search::{
    Episode, SearchConfig, SearchMethod, SearchResult, SystemFactory, episode_return, search,
    search_from, search_params,
};
