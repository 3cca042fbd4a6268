//! Downstream tasks: rewards on (observation, action), evaluated on whole batches.

use crate::error::{Error, Result};

/// A reward on (observation, action), the objective of a downstream task solved zero-shot
/// with a learned model.
pub trait Task: Send + Sync {
    /// A short name, such as `"swing-up"`.
    fn name(&self) -> &str;
    /// Length of an observation this task reads.
    fn observation_dim(&self) -> usize;
    /// Length of an action this task reads.
    fn action_dim(&self) -> usize;
    /// Rewards of a batch: `observations` is `n × observation_dim` and `actions` is
    /// `n × action_dim`, both row-major; `out` receives `n` rewards.
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()>;

    /// The reward of one (observation, action) pair.
    fn reward(&self, observation: &[f64], action: &[f64]) -> Result<f64> {
        let mut out = [0.0];
        self.reward_batch(observation, action, &mut out)?;
        Ok(out[0])
    }

    /// Whether rewards are the system's own ([`crate::Step::reward`], a Gymnasium
    /// environment's) rather than this task's: model-free learners then take the system's.
    fn is_system_reward(&self) -> bool {
        false
    }
}

/// Checks the shapes of a [`Task::reward_batch`] call; returns the batch size.
pub fn check_batch(
    task: &dyn Task,
    observations: &[f64],
    actions: &[f64],
    out: &[f64],
) -> Result<usize> {
    let n = out.len();
    let (d_o, d_a) = (task.observation_dim(), task.action_dim());
    if observations.len() != n * d_o {
        return Err(Error::Dimension {
            what: "task observations (n × observation_dim)",
            expected: n * d_o,
            got: observations.len(),
        });
    }
    if actions.len() != n * d_a {
        return Err(Error::Dimension {
            what: "task actions (n × action_dim)",
            expected: n * d_a,
            got: actions.len(),
        });
    }
    Ok(n)
}
