//! Robustness: policies that stay good when the world differs from the one they were
//! trained on. [`search`] finds parametric policies by derivative-free search with a robust
//! objective.

pub mod policy;
pub mod search;

pub use policy::PolicyKind;
pub use search::{SearchConfig, SearchMethod, SearchResult, SystemFactory, episode_return, search};
