//! Model-free robust RL behind `rfx rl` and `rfx.rl`: PPO, A-PPO (the state-adversarial
//! regulariser), black-box A-PPO (alternating with a learned observation adversary), DQN and
//! Double DQN on the built-in systems; attacks on trained agents; the SA-PPO protocol
//! (many seeds, medians, the strongest attack) as one comparison.
//!
//! Settings are one [`RlConfig`], read from TOML over the defaults. ε is in units of each
//! observation's std under a uniformly random policy (as in the observation-noise
//! experiment of `rfx robust`), measured once per environment from the seed.
//!
//! # Example
//! ```
//! use rfx_lab::rl::{self, Algorithm, RlConfig};
//! let mut config = RlConfig { steps: 2048, algorithm: Algorithm::Ppo, ..RlConfig::default() };
//! config.evaluation.episodes = 2;
//! config.evaluation.adversary_steps = 2048;
//! let trained = rl::train(&config, None, |_| Ok(()))?;
//! assert_eq!(trained.history.len(), 1);
//! let rows = rl::attack(&trained.file, &config.evaluation, &[0.1], 0, None, |_| Ok(()))?;
//! assert!(rows.iter().any(|r| r.attack == rfx_rl::attack::AttackKind::Random));
//! # Ok::<(), rfx_lab::Error>(())
//! ```

mod agent;
mod compare;
mod noise;
mod run;

use std::path::Path;

use rfx_core::{System, Task};
use rfx_rl::attack::{Alternation, AttackKind};
use rfx_rl::dqn::DqnConfig;
use rfx_rl::env::{ActionSpace, SystemReward};
use rfx_rl::ppo::{Objective, PpoConfig};
use rfx_sim::{
    CartPole, CartPoleBalance, CartPoleConfig, ObservationNoise, Pendulum, PendulumConfig,
    PendulumSwingUp,
};

pub use agent::{AGENT_FORMAT, AgentFile, SavedAgent};
pub use compare::{
    CompareReport, Summary, compare, read_rows_csv, rows_csv, summarize, summary_table,
};
pub use noise::{RlNoiseTable, check_levels, noise_markdown, noise_table};
pub use run::{
    AttackRow, Trained, attack, attack_in, attack_table, log_header, train, train_attacked,
    train_attacked_in,
};

use crate::error::Result;
use crate::settings::{Layer, merge};

rfx_core::name_enum! {
    /// The environments of `rfx rl`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub enum RlEnv as "rl environment" {
        /// CartPole-v1: the balance cart-pole with two actions (±10 N), 500 steps.
        #[default]
        CartPole => "cartpole" | "cartpole-discrete",
        /// The balance cart-pole with a continuous force in [−10, 10] N, 500 steps.
        CartPoleContinuous => "cartpole-continuous",
        /// The pendulum swing-up (Gymnasium's reward), 200 steps.
        Pendulum => "pendulum",
        /// Worlds a front end supplies (a Gymnasium environment through `rfx.rl`): the
        /// settings of such a run, which the CLI cannot rebuild.
        External => "external",
    }
}

/// The worlds a run learns and is tested in: a built-in environment ([`RlEnv`]) or one a
/// front end supplies (a Gymnasium environment through `rfx.rl`).
pub trait Worlds: Sync {
    /// What the logs call it.
    fn label(&self) -> String;
    /// `n` fresh worlds, with Gaussian observation `noise` when given.
    fn make(&self, n: usize, noise: Option<&ObservationNoise>) -> Result<Vec<Box<dyn System>>>;
    /// The reward.
    fn reward(&self) -> Box<dyn Task>;
    /// The agent's actions.
    fn actions(&self) -> ActionSpace;
    /// Steps per episode (the time limit, where learners bootstrap).
    fn episode_steps(&self) -> usize;
}

impl Worlds for RlEnv {
    fn label(&self) -> String {
        self.to_string()
    }
    fn make(&self, n: usize, noise: Option<&ObservationNoise>) -> Result<Vec<Box<dyn System>>> {
        self.noisy_worlds(n, noise)
    }
    fn reward(&self) -> Box<dyn Task> {
        self.task()
    }
    fn actions(&self) -> ActionSpace {
        self.space()
    }
    fn episode_steps(&self) -> usize {
        self.horizon()
    }
}

/// The std of each observation of `worlds` over `episodes` episodes of a uniformly random
/// policy (the unit of ε).
pub fn random_std(worlds: &dyn Worlds, episodes: usize, seed: u64) -> Result<Vec<f64>> {
    let make = || -> rfx_core::Result<Box<dyn System>> {
        worlds
            .make(1, None)
            .map_err(|e| rfx_core::Error::invalid("rl environment", worlds.label(), e.to_string()))?
            .pop()
            .ok_or_else(|| rfx_core::Error::invalid("rl environment", worlds.label(), "one world"))
    };
    Ok(rfx_rl::robust::random_policy_std(
        &make,
        episodes,
        worlds.episode_steps(),
        seed,
    )?)
}

impl RlEnv {
    /// `n` fresh worlds.
    pub fn worlds(self, n: usize) -> Result<Vec<Box<dyn System>>> {
        self.noisy_worlds(n, None)
    }

    /// `n` fresh worlds whose observations carry Gaussian `noise` (none: exact observations).
    pub fn noisy_worlds(
        self,
        n: usize,
        noise: Option<&ObservationNoise>,
    ) -> Result<Vec<Box<dyn System>>> {
        (0..n)
            .map(|_| -> Result<Box<dyn System>> {
                Ok(match self {
                    RlEnv::External => {
                        return Err(crate::Error::Config(
                            "rl env `external`: its worlds come from a front end (rfx.rl.train \
                             with a Gymnasium environment); the built-in ones are cartpole, \
                             cartpole-continuous and pendulum"
                                .into(),
                        ));
                    }
                    RlEnv::CartPole | RlEnv::CartPoleContinuous => {
                        Box::new(CartPole::new(CartPoleConfig {
                            noise: noise.cloned(),
                            ..CartPoleConfig::balance()
                        })?)
                    }
                    RlEnv::Pendulum => Box::new(Pendulum::new(PendulumConfig {
                        noise: noise.cloned(),
                        ..PendulumConfig::default()
                    })?),
                })
            })
            .collect()
    }

    /// The reward.
    pub fn task(self) -> Box<dyn Task> {
        match self {
            RlEnv::CartPole | RlEnv::CartPoleContinuous => Box::new(CartPoleBalance::default()),
            RlEnv::Pendulum => Box::new(PendulumSwingUp::default()),
            // Never stepped: an external run's worlds, and so its reward, come with them.
            RlEnv::External => Box::new(SystemReward::new(0, 0)),
        }
    }

    /// The agent's actions.
    pub fn space(self) -> ActionSpace {
        match self {
            RlEnv::CartPole => ActionSpace::left_right(),
            RlEnv::CartPoleContinuous | RlEnv::Pendulum | RlEnv::External => {
                ActionSpace::Continuous { dim: 1 }
            }
        }
    }

    /// Steps per episode.
    pub fn horizon(self) -> usize {
        match self {
            RlEnv::CartPole | RlEnv::CartPoleContinuous => 500,
            RlEnv::Pendulum | RlEnv::External => 200,
        }
    }

    /// The std of each observation over `episodes` episodes of a uniformly random policy
    /// (the unit of ε).
    pub fn random_std(self, episodes: usize, seed: u64) -> Result<Vec<f64>> {
        random_std(&self, episodes, seed)
    }
}

rfx_core::name_enum! {
    /// The learning algorithms of `rfx rl`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub enum Algorithm as "rl algorithm" {
        /// PPO with the clipped surrogate.
        #[default]
        Ppo => "ppo",
        /// A-PPO: PPO (adaptive KL by default) with the state-adversarial regulariser.
        APpo => "a-ppo",
        /// Black-box A-PPO: PPO trained against a learned observation adversary, in
        /// alternating phases (ATLA).
        APpoBlackBox => "a-ppo-bb" | "atla",
        /// Black-box A-PPO with A-PPO's regulariser on the protagonist (ATLA-SA): trained
        /// against the learned adversary and the worst case in B(s) at once.
        APpoBlackBoxSa => "a-ppo-bb-sa" | "atla-sa",
        /// DQN.
        Dqn => "dqn",
        /// Double DQN.
        Ddqn => "ddqn" | "double-dqn",
    }
}

impl Algorithm {
    /// Whether the algorithm trains against attacks of radius ε, so that it is trained once
    /// per ε (the others once, and attacked at every ε).
    pub fn trains_at_epsilon(self) -> bool {
        self.is_regularized() || self.is_alternating()
    }

    /// Whether it trains in alternating phases against a learned adversary.
    pub fn is_alternating(self) -> bool {
        matches!(self, Algorithm::APpoBlackBox | Algorithm::APpoBlackBoxSa)
    }

    /// Whether its policy carries the state-adversarial regulariser (`[a_ppo]`).
    pub fn is_regularized(self) -> bool {
        matches!(self, Algorithm::APpo | Algorithm::APpoBlackBoxSa)
    }

    /// Whether it learns a Q-network (discrete actions only).
    pub fn is_q_learning(self) -> bool {
        matches!(self, Algorithm::Dqn | Algorithm::Ddqn)
    }
}

/// A-PPO's regulariser settings (its radius is the run's ε).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct APpoSettings {
    /// The objective A-PPO optimises with its regulariser; the source document integrates
    /// the adaptive KL penalty.
    pub objective: Objective,
    /// The regulariser's weight.
    pub weight: f64,
    /// Projected gradient steps of its inner maximisation.
    pub steps: usize,
    /// The share of training over which the radius grows linearly from 0 to ε (0: the
    /// full ε from the first iteration).
    pub ramp: f64,
}

impl Default for APpoSettings {
    fn default() -> Self {
        APpoSettings {
            objective: Objective::adaptive_kl(0.01, 1.0),
            weight: 1.0,
            steps: 10,
            ramp: 0.0,
        }
    }
}

/// How trained agents are evaluated and attacked.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSettings {
    /// Deterministic episodes per evaluation.
    pub episodes: usize,
    /// The radii ε the agents are attacked at (and A-PPO trained at).
    pub epsilons: Vec<f64>,
    /// The attacks; the strongest is the one with the lowest mean return.
    pub attacks: Vec<AttackKind>,
    /// Gradient steps of the critic and divergence attacks.
    pub attack_steps: usize,
    /// Training steps of the learned adversary against each frozen agent.
    pub adversary_steps: u64,
    /// Probability of an attack at each step.
    pub p_attack: f64,
    /// Random-policy episodes that set the unit of ε.
    pub std_episodes: usize,
}

impl Default for EvalSettings {
    fn default() -> Self {
        EvalSettings {
            episodes: 20,
            epsilons: vec![0.1, 0.2, 0.3],
            attacks: vec![
                AttackKind::Random,
                AttackKind::Critic,
                AttackKind::Divergence,
                AttackKind::Learned,
            ],
            attack_steps: 10,
            adversary_steps: 100_000,
            p_attack: 1.0,
            std_episodes: 100,
        }
    }
}

/// Everything `rfx rl` reads.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RlConfig {
    /// The environment.
    pub env: RlEnv,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Environment steps of training (the protagonist's, for black-box A-PPO).
    pub steps: u64,
    /// The seed of everything random in the run.
    pub seed: u64,
    /// The radius A-PPO and black-box A-PPO train at.
    pub epsilon: f64,
    /// Gaussian observation noise during training, β in the same units as ε (each
    /// dimension's std is β times its random-policy std); 0 trains on exact observations.
    pub noise: f64,
    /// PPO's settings (also the protagonist's in A-PPO); its `regularizer` is set from
    /// `a_ppo` and `epsilon`, so it must stay unset here.
    pub ppo: PpoConfig,
    /// A-PPO's regulariser.
    pub a_ppo: APpoSettings,
    /// Black-box A-PPO's phases and adversary.
    pub alternation: Alternation,
    /// DQN's and Double DQN's settings (`double` is set by the algorithm).
    pub dqn: DqnConfig,
    /// Evaluation and attacks.
    pub evaluation: EvalSettings,
}

impl Default for RlConfig {
    fn default() -> Self {
        RlConfig {
            env: RlEnv::CartPole,
            algorithm: Algorithm::Ppo,
            steps: 100_000,
            seed: 0,
            epsilon: 0.3,
            noise: 0.0,
            ppo: PpoConfig::default(),
            a_ppo: APpoSettings::default(),
            alternation: Alternation::default(),
            dqn: DqnConfig::default(),
            evaluation: EvalSettings::default(),
        }
    }
}

impl RlConfig {
    /// The training settings that tell this algorithm's variants apart, as a short label
    /// (`adaptive-kl w1 pgd10`, `clip alt5+5`): the objective; A-PPO's weight, PGD steps and
    /// ramp; the alternation's phases; training noise. The protocol's medians group agents by
    /// it, so that two variants' seeds are never pooled. `-` when none apply.
    pub fn variant(&self) -> String {
        let mut parts: Vec<String> = Vec::new();
        if !self.algorithm.is_q_learning() {
            let objective = if self.algorithm.is_regularized() {
                self.a_ppo.objective
            } else {
                self.ppo.objective
            };
            parts.push(objective.kind.name().to_string());
        }
        if self.algorithm.is_regularized() {
            parts.push(format!("w{}", self.a_ppo.weight));
            parts.push(format!("pgd{}", self.a_ppo.steps));
            if self.a_ppo.ramp > 0.0 {
                parts.push(format!("ramp{}", self.a_ppo.ramp));
            }
        }
        if self.algorithm.is_alternating() {
            parts.push(format!(
                "alt{}+{}",
                self.alternation.protagonist_iterations, self.alternation.adversary_iterations
            ));
        }
        if self.noise > 0.0 {
            parts.push(format!("noise{}", self.noise));
        }
        if parts.is_empty() {
            "-".into()
        } else {
            parts.join(" ")
        }
    }
}

fn invalid(name: &str, value: impl std::fmt::Display, expected: &str) -> crate::Error {
    rfx_core::Error::invalid(name, value, expected).into()
}

impl RlConfig {
    /// Checks every setting, before anything is allocated.
    pub fn validate(&self) -> Result<()> {
        self.validate_in(&self.env)
    }

    /// [`RlConfig::validate`] for a run in `worlds` rather than the built-in `env`.
    pub fn validate_in(&self, worlds: &dyn Worlds) -> Result<()> {
        if self.steps == 0 {
            return Err(invalid("rl steps", 0, "at least 1"));
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(invalid(
                "rl epsilon",
                self.epsilon,
                "a finite number ≥ 0 (in units of each observation's std)",
            ));
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(invalid(
                "rl noise",
                self.noise,
                "a finite number ≥ 0 (in units of each observation's std)",
            ));
        }
        if self.ppo.regularizer.is_some() {
            return Err(invalid(
                "rl ppo.regularizer",
                "set",
                "unset: the algorithm a-ppo sets it from [a_ppo] and epsilon",
            ));
        }
        let d = worlds
            .make(1, None)?
            .first()
            .map(|w| w.observation_dim())
            .unwrap_or(0);
        self.ppo.validate(d)?;
        self.alternation.adversary.validate(d)?;
        self.dqn.validate(d)?;
        if self.algorithm.is_q_learning() && !worlds.actions().is_discrete() {
            return Err(invalid(
                "rl algorithm",
                self.algorithm,
                &format!(
                    "a policy-gradient algorithm for the continuous {} (dqn and ddqn need \
                     discrete actions: env = \"cartpole\")",
                    worlds.label()
                ),
            ));
        }
        if !(self.a_ppo.weight.is_finite() && self.a_ppo.weight >= 0.0) {
            return Err(invalid(
                "rl a_ppo.weight",
                self.a_ppo.weight,
                "finite and ≥ 0",
            ));
        }
        if self.a_ppo.steps == 0 {
            return Err(invalid("rl a_ppo.steps", 0, "at least 1"));
        }
        if !(0.0..=1.0).contains(&self.a_ppo.ramp) {
            return Err(invalid(
                "rl a_ppo.ramp",
                self.a_ppo.ramp,
                "a share of training in [0, 1]",
            ));
        }
        if self.algorithm.is_alternating() && self.alternation.adversary.envs != self.ppo.envs {
            return Err(invalid(
                "rl alternation.adversary.envs",
                self.alternation.adversary.envs,
                &format!("the protagonist's ppo.envs = {}", self.ppo.envs),
            ));
        }
        if !(0.0..=1.0).contains(&self.alternation.p_attack) {
            return Err(invalid(
                "rl alternation.p_attack",
                self.alternation.p_attack,
                "a probability in [0, 1]",
            ));
        }
        let e = &self.evaluation;
        for (name, v) in [
            ("rl evaluation.episodes", e.episodes),
            ("rl evaluation.std_episodes", e.std_episodes),
            ("rl evaluation.attack_steps", e.attack_steps),
        ] {
            if v == 0 {
                return Err(invalid(name, 0, "at least 1"));
            }
        }
        rfx_core::memory::Need::count(
            "rl evaluation.episodes",
            &[e.episodes, d * 8 + 16],
            "values",
            8,
        )
        .check()?;
        if e.epsilons.is_empty() {
            return Err(invalid(
                "rl evaluation.epsilons",
                "[]",
                "at least one radius",
            ));
        }
        if let Some(x) = e.epsilons.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
            return Err(invalid(
                "rl evaluation.epsilons",
                x,
                "finite radii ≥ 0 (in units of each observation's std)",
            ));
        }
        if !(0.0..=1.0).contains(&e.p_attack) {
            return Err(invalid(
                "rl evaluation.p_attack",
                e.p_attack,
                "a probability in [0, 1]",
            ));
        }
        if e.attacks.contains(&AttackKind::Learned) && e.adversary_steps == 0 {
            return Err(invalid(
                "rl evaluation.adversary_steps",
                0,
                "at least 1 when the learned attack is run",
            ));
        }
        Ok(())
    }
}

/// Reads an [`RlConfig`] from TOML over the defaults; unknown keys are an error.
pub fn load(path: &Path) -> Result<RlConfig> {
    configure([Layer::toml_file(path)?])
}

/// The defaults with `layers` merged over them, validated.
pub fn configure(layers: impl IntoIterator<Item = Layer>) -> Result<RlConfig> {
    let config: RlConfig = merge(&RlConfig::default(), layers)?;
    config.validate()?;
    Ok(config)
}

/// The settings as TOML, the format `--config` reads (`dqn.double` as the algorithm sets it).
pub fn config_toml(config: &RlConfig) -> Result<String> {
    // `dqn.double` follows the algorithm: show what will run.
    let mut effective = config.clone();
    effective.dqn = dqn_config(config);
    crate::settings::to_toml(&effective)
}

/// The DQN settings of `algorithm`.
fn dqn_config(config: &RlConfig) -> DqnConfig {
    DqnConfig {
        double: config.algorithm == Algorithm::Ddqn,
        ..config.dqn.clone()
    }
}

/// Whether `log` is a run log of `rfx rl` (its `/run/config` names an `rfx rl` algorithm).
pub fn is_rl_log(log: &rfx_core::record::RunLog) -> bool {
    log.header["strategy"]
        .as_str()
        .is_some_and(|s| s.parse::<Algorithm>().is_ok())
        && log.header["config"].get("algorithm").is_some()
}

/// What `rfx inspect` prints of an `rfx rl` log after its status line: the settings as
/// TOML, the iterations (every tenth, and the last, of each learner) and the returns under
/// each attack.
pub fn log_tables(log: &rfx_core::record::RunLog) -> Result<String> {
    use std::fmt::Write as _;
    let config: RlConfig = serde_json::from_value(log.header["config"].clone())
        .map_err(|e| crate::Error::Config(format!("{}: /run/config: {e}", log.path.display())))?;
    let mut out = config_toml(&config)?;
    let iterations = log.messages("/rl/iteration");
    let _ = writeln!(out, "\n[iterations] {}", iterations.len());
    let _ = writeln!(
        out,
        "{:<12} {:>9} {:>9} {:>10} {:>10} {:>8} {:>8} {:>10}",
        "learner", "iteration", "steps", "return", "loss", "entropy", "kl", "regulariser"
    );
    let n = iterations.len();
    for (i, (_, m)) in iterations.iter().enumerate() {
        let it: rfx_core::record::message::RlIteration = serde_json::from_value(m.clone())
            .map_err(|e| crate::Error::Config(format!("/rl/iteration: {e}")))?;
        if !it.iteration.is_multiple_of(10) && i + 1 != n && it.iteration != 1 {
            continue;
        }
        let ret = it
            .mean_return
            .map_or_else(|| "-".to_string(), |r| format!("{r:.1}"));
        let _ = writeln!(
            out,
            "{:<12} {:>9} {:>9} {:>10} {:>10.4} {:>8.3} {:>8.4} {:>10.4}",
            it.learner, it.iteration, it.steps, ret, it.loss, it.entropy, it.kl, it.regularizer
        );
    }
    let evaluations = log.messages("/rl/evaluation");
    let _ = writeln!(out, "\n[returns] {} evaluations", evaluations.len());
    let _ = writeln!(
        out,
        "{:<10} {:>6} {:>8} {:>9} {:>9}",
        "attack", "ε", "p_attack", "episodes", "mean"
    );
    for (_, m) in evaluations {
        let e: rfx_core::record::message::RlEvaluation = serde_json::from_value(m.clone())
            .map_err(|e| crate::Error::Config(format!("/rl/evaluation: {e}")))?;
        let _ = writeln!(
            out,
            "{:<10} {:>6} {:>8} {:>9} {:>9.1}",
            e.attack,
            e.epsilon,
            e.p_attack,
            e.returns.len(),
            e.mean
        );
    }
    Ok(out)
}
