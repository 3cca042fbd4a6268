//! Model-free reinforcement learning: the pieces PPO and its robust variants are built from.
//!
//! - [`gae`]: advantages and critic targets by GAE(λ), with terminations and time limits told
//!   apart;
//! - [`normalize`]: running observation statistics, merged batch by batch in a fixed order.

pub mod gae;
pub mod normalize;
