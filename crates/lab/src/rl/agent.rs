//! Trained agents on disk: one JSON file with the agent (networks, observation statistics),
//! the settings it was trained with and the unit of ε, so that `rfx rl attack` and Python
//! can load it back and act exactly as it did.

use std::path::Path;

use rfx_rl::dqn::QAgent;
use rfx_rl::policy::{Agent, PpoAgent};

use super::RlConfig;
use crate::error::{Error, Result};
use crate::output::OutputFile;

/// The `format` field of an agent file.
pub const AGENT_FORMAT: &str = "rfx-rl-agent";

/// The agent file layout's version; a reader refuses a larger one.
const AGENT_VERSION: u32 = 1;

/// A trained agent of either family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", content = "agent", rename_all = "kebab-case")]
pub enum SavedAgent {
    /// PPO, A-PPO or black-box A-PPO: the policy and its critic.
    Ppo(PpoAgent),
    /// DQN or Double DQN: the Q-network.
    Q(QAgent),
}

impl SavedAgent {
    /// The agent, for evaluation and attacks.
    pub fn as_agent(&self) -> &dyn Agent {
        match self {
            SavedAgent::Ppo(a) => a,
            SavedAgent::Q(a) => a,
        }
    }
}

/// What an agent file holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentFile {
    /// Always [`AGENT_FORMAT`].
    pub format: String,
    /// The layout's version.
    pub version: u32,
    /// The settings of the training run (environment, algorithm, seed, ε).
    pub config: RlConfig,
    /// Each observation's std under a random policy: ε's unit.
    pub observation_std: Vec<f64>,
    /// The agent.
    pub agent: SavedAgent,
}

impl AgentFile {
    /// Wraps a trained agent.
    pub fn new(config: RlConfig, observation_std: Vec<f64>, agent: SavedAgent) -> AgentFile {
        AgentFile {
            format: AGENT_FORMAT.into(),
            version: AGENT_VERSION,
            config,
            observation_std,
            agent,
        }
    }

    /// Writes the file whole (checked with [`OutputFile`] before anything is written).
    pub fn save(&self, path: &Path) -> Result<()> {
        let out = OutputFile::new("agent file", path)?;
        let text = serde_json::to_string(self).map_err(|e| Error::Output {
            what: "agent file",
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        out.write(&text)
    }

    /// Reads an agent file, refusing other files with what was found.
    pub fn load(path: &Path) -> Result<AgentFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            Error::Config(format!("{}: not an agent file (JSON: {e})", path.display()))
        })?;
        if value["format"] != AGENT_FORMAT {
            return Err(Error::Config(format!(
                "{}: not an agent file (format {}; expected \"{AGENT_FORMAT}\", as `rfx rl train --out` writes)",
                path.display(),
                value["format"]
            )));
        }
        match value["version"].as_u64() {
            Some(v) if v <= u64::from(AGENT_VERSION) => {}
            v => {
                return Err(Error::Config(format!(
                    "{}: agent file version {v:?}; this rfx reads versions up to {AGENT_VERSION}",
                    path.display()
                )));
            }
        }
        let file: AgentFile = serde_json::from_value(value)
            .map_err(|e| Error::Config(format!("{}: damaged agent file: {e}", path.display())))?;
        if file.observation_std.len() != file.agent.as_agent().observation_dim() {
            return Err(Error::Config(format!(
                "{}: damaged agent file: {} observation stds for an agent of {} observations",
                path.display(),
                file.observation_std.len(),
                file.agent.as_agent().observation_dim()
            )));
        }
        Ok(file)
    }
}
