//! Model-free reinforcement learning: the pieces PPO and its robust variants are built from.
//!
//! - [`adam`]: Adam over `f64` parameters and global-norm gradient clipping;
//! - [`dist`]: the policies' action distributions (diagonal Gaussian, categorical), with the
//!   gradients of their log-probabilities, entropies and KL divergences;
//! - [`gae`]: advantages and critic targets by GAE(λ), with terminations and time limits told
//!   apart;
//! - [`net`]: a small MLP whose backward pass gives the gradient with respect to both the
//!   parameters and the inputs;
//! - [`normalize`]: running observation statistics, merged batch by batch in a fixed order.

pub mod adam;
pub mod dist;
pub mod gae;
pub mod net;
pub mod normalize;
