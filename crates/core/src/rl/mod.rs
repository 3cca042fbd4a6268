//! Model-free reinforcement learning: the pieces PPO and its robust variants are built from.
//!
//! - [`adam`]: Adam over `f64` parameters and global-norm gradient clipping;
//! - [`dqn`]: DQN and Double DQN (replay, soft target updates, ε-greedy);
//! - [`env`]: vectorised episodes on [`crate::Batch`] with a task's reward and a time limit,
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
//! - [`ppo`]: PPO (clipped or adaptive-KL) and A-PPO's state-adversarial regulariser.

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
