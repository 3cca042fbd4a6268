//! Planning: iCEM over box-bounded sequences and model-predictive control through a learned
//! model for every exploration strategy; convex MPC (sequential QPs) for constrained tasks.

pub mod convex;
pub mod filter;
pub mod icem;
pub mod mpc;
pub mod mpc_config;
pub mod objective;
pub mod rhucrl;
pub(crate) mod rollout;
pub mod safety;

pub use convex::{ConvexMpc, ConvexMpcConfig, ConvexPlan, QpStatus, Tracking};
pub use filter::{FilterConfig, Filtered, SafetyFilter};
pub use icem::{ColoredNoise, Icem, IcemConfig, Plan, Scores};
pub use mpc::{Decision, Mpc, PessimisticMpc};
pub use mpc_config::MpcConfig;
pub use objective::{ExplorationReward, Objective, Strategy, information_gain};
pub use rhucrl::{RobustMpc, RobustStrategy};
pub use safety::{Safety, StateConstraint};
