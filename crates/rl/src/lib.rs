//! `rfx-rl`: model-free reinforcement learning and derivative-free robust policy search on
//! rfx-core's [`System`](rfx_core::System)s, batched with [`rfx_core::Batch`] and seeded with
//! [`rfx_core::seed`].
//!
//! - [`adam`]: Adam over `f64` parameters and global-norm gradient clipping;
//! - [`dqn`]: DQN and Double DQN (replay, soft target updates, ε-greedy);
//! - [`env`]: vectorised episodes on [`rfx_core::Batch`] with a task's reward and a time limit,
//!   and [`env::Environment`], what a learner acts in;
//! - [`attack`]: observation attacks (random, critic, policy divergence, a learned
//!   adversary), evaluation under attack, and the adversary's training;
//! - [`dist`]: the policies' action distributions (diagonal Gaussian, categorical), with the
//!   gradients of their log-probabilities, entropies and KL divergences;
//! - [`gae`]: advantages and critic targets by GAE(λ), with terminations and time limits told
//!   apart;
//! - [`net`]: a small MLP whose backward pass gives the gradient with respect to both the
//!   parameters and the inputs;
//! - [`normalize`]: running observation statistics, merged batch by batch in a fixed order;
//! - [`policy`]: policies, PPO's agent, and [`policy::Agent`], what attacks need of an agent;
//! - [`ppo`]: PPO (clipped or adaptive-KL) and A-PPO's state-adversarial regulariser;
//! - [`robust`]: parametric policies found by derivative-free search with a robust
//!   objective, and how they hold up against other parameters, adversaries and noise.
//!
//! Every failure is an [`Error`], rfx-core's error: the learners fail only in the ways the
//! engine does (settings, dimensions, non-finite values, memory), so one type serves both.
//!
//! # Example
//! A linear policy `a = clip(W s + b, −1, 1)` as robust search sees it, a flat vector:
//! ```
//! use rfx_rl::robust::PolicyKind;
//!
//! let params = [-2.0, 0.5]; // W = [−2], b = [0.5]
//! assert_eq!(PolicyKind::Linear.params(1, 1)?, params.len());
//! let mut action = [0.0];
//! PolicyKind::Linear.act(&params, 1, &[0.1], &mut action)?;
//! assert_eq!(action, [0.5 - 2.0 * 0.1]);
//! PolicyKind::Linear.act(&params, 1, &[1.0], &mut action)?;
//! assert_eq!(action, [-1.0]); // clipped
//! # Ok::<(), rfx_rl::Error>(())
//! ```

pub mod adam;
pub mod attack;
pub mod dist;
pub mod dqn;
pub mod env;
pub mod gae;
pub mod net;
pub mod normalize;
pub mod policy;
pub mod ppo;
pub mod robust;

pub use rfx_core::error::{Error, Result};
