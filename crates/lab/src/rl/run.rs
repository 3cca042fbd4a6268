//! One training run (`rfx rl train`) and the attacks on a trained agent (`rfx rl attack`).

use std::path::PathBuf;
use std::time::Instant;

use rfx_core::record::Recorder;
use rfx_core::record::message::{RlEvaluation, RlIteration, RunConfig, SystemInfo};
use rfx_core::seed::derive;
use rfx_rl::attack::{self, Attack, AttackKind, Learner};
use rfx_rl::dqn::{self, DqnReport};
use rfx_rl::env::{TaskEnv, VecEnv};
use rfx_rl::ppo::{self, Iteration, PpoConfig, Regularizer};
use rfx_sim::ObservationNoise;

use super::{
    AgentFile, Algorithm, EvalSettings, RlConfig, RlEnv, SavedAgent, Worlds, dqn_config, random_std,
};
use crate::error::{Error, Result};
use crate::session::LogTarget;

/// A finished training run.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The agent with its settings, ready to save.
    pub file: AgentFile,
    /// Every iteration, as logged.
    pub history: Vec<RlIteration>,
    /// The agent's unattacked returns after training.
    pub nominal: AttackRow,
    /// Wall-clock seconds of training and the final evaluation.
    pub seconds: f64,
    /// The run log, when one was written.
    pub log: Option<PathBuf>,
}

/// The returns of one agent under one attack.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AttackRow {
    /// The environment.
    pub env: RlEnv,
    /// The agent's algorithm.
    pub algorithm: Algorithm,
    /// Its variant ([`RlConfig::variant`]; empty in CSVs written before the column).
    pub variant: String,
    /// The training seed.
    pub seed: u64,
    /// The radius the agent was trained at (A-PPO and black-box A-PPO; 0 for the others).
    pub train_epsilon: f64,
    /// Black-box A-PPO's training attack probability (1 for the others).
    pub train_p_attack: f64,
    /// The attack's radius (0 for the unattacked returns).
    pub epsilon: f64,
    /// The attack.
    pub attack: AttackKind,
    /// Probability of an attack at each step.
    pub p_attack: f64,
    /// Mean return.
    pub mean: f64,
    /// Population std of the returns.
    pub std: f64,
    /// Every episode's return, in seed order.
    pub returns: Vec<f64>,
}

impl AttackRow {
    fn new(config: &RlConfig, epsilon: f64, attack: AttackKind, p: f64, returns: Vec<f64>) -> Self {
        let n = returns.len().max(1) as f64;
        let mean = returns.iter().sum::<f64>() / n;
        let std = (returns.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n).sqrt();
        AttackRow {
            env: config.env,
            algorithm: config.algorithm,
            variant: config.variant(),
            seed: config.seed,
            train_epsilon: if config.algorithm.trains_at_epsilon() {
                config.epsilon
            } else {
                0.0
            },
            train_p_attack: if config.algorithm.is_alternating() {
                config.alternation.p_attack
            } else {
                1.0
            },
            epsilon,
            attack,
            p_attack: p,
            mean,
            std,
            returns,
        }
    }

    fn message(&self) -> RlEvaluation {
        RlEvaluation {
            attack: self.attack.name().to_string(),
            epsilon: self.epsilon,
            mean: self.mean,
            p_attack: self.p_attack,
            returns: self.returns.clone(),
        }
    }
}

/// The `/run/config` of an `rfx rl` log: the settings, the system, the algorithm as the
/// strategy.
pub fn log_header(config: &RlConfig) -> Result<RunConfig> {
    header_in(&config.env, config)
}

fn header_in(worlds: &dyn Worlds, config: &RlConfig) -> Result<RunConfig> {
    let world = worlds
        .make(1, None)?
        .pop()
        .ok_or_else(|| Error::Config(format!("rl environment {}: no world", worlds.label())))?;
    let bounds = world.action_bounds();
    Ok(RunConfig {
        config: serde_json::to_value(config)
            .map_err(|e| Error::Config(format!("rl settings: {e}")))?,
        evaluation_sets: Vec::new(),
        model: if config.algorithm.is_q_learning() {
            "q-network".into()
        } else {
            "policy+critic".into()
        },
        rfx_version: env!("CARGO_PKG_VERSION").to_string(),
        schema_version: rfx_core::record::SCHEMA_VERSION,
        seed: config.seed,
        strategy: config.algorithm.name().to_string(),
        system: SystemInfo {
            action_dim: world.action_dim(),
            action_high: bounds.high().to_vec(),
            action_low: bounds.low().to_vec(),
            dt: world.dt(),
            name: worlds.label(),
            observation_dim: world.observation_dim(),
        },
        tasks: vec![worlds.reward().name().to_string()],
    })
}

fn ppo_message(learner: &str, it: &Iteration) -> RlIteration {
    RlIteration {
        beta: it.beta,
        clip_fraction: it.clip_fraction,
        entropy: it.entropy,
        episodes: it.episodes.len(),
        iteration: it.iteration,
        kl: it.kl,
        learner: learner.into(),
        loss: it.policy_loss,
        mean_return: it.mean_return(),
        regularizer: it.regularizer,
        steps: it.steps,
        value_loss: it.value_loss,
    }
}

fn dqn_message(r: &DqnReport, iteration: u64) -> RlIteration {
    RlIteration {
        beta: 0.0,
        clip_fraction: 0.0,
        entropy: r.epsilon,
        episodes: r.episodes.len(),
        iteration,
        kl: 0.0,
        learner: "agent".into(),
        loss: r.loss,
        mean_return: r.mean_return(),
        regularizer: 0.0,
        steps: r.steps,
        value_loss: r.mean_q,
    }
}

/// Trains the agent `config` describes, logging every iteration to `log` (when given) and
/// handing it to `progress` (whose error, a Ctrl-C say, stops training); then evaluates it
/// unattacked. A run that fails still finishes its log, with the error.
pub fn train(
    config: &RlConfig,
    log: Option<&LogTarget>,
    progress: impl FnMut(&RlIteration) -> rfx_core::Result<()>,
) -> Result<Trained> {
    Ok(train_attacked(config, log, &[], progress, |_| Ok(()))?.0)
}

/// [`train`], then [`attack`] at `epsilons` (none: no attacks) with the run's evaluation
/// settings, into the same log.
pub fn train_attacked(
    config: &RlConfig,
    log: Option<&LogTarget>,
    epsilons: &[f64],
    progress: impl FnMut(&RlIteration) -> rfx_core::Result<()>,
    on_row: impl FnMut(&AttackRow) -> rfx_core::Result<()>,
) -> Result<(Trained, Vec<AttackRow>)> {
    train_attacked_in(&config.env, config, log, epsilons, progress, on_row)
}

/// [`train_attacked`] in `worlds` (a front end's environment) rather than the built-in
/// `config.env`.
pub fn train_attacked_in(
    worlds: &dyn Worlds,
    config: &RlConfig,
    log: Option<&LogTarget>,
    epsilons: &[f64],
    mut progress: impl FnMut(&RlIteration) -> rfx_core::Result<()>,
    mut on_row: impl FnMut(&AttackRow) -> rfx_core::Result<()>,
) -> Result<(Trained, Vec<AttackRow>)> {
    config.validate_in(worlds)?;
    let start = Instant::now();
    let mut recorder = log
        .map(|l| l.create_with(header_in(worlds, config)?))
        .transpose()?;
    let outcome =
        train_logged(worlds, config, recorder.as_mut(), &mut progress, start).and_then(|t| {
            let rows = if epsilons.is_empty() {
                Vec::new()
            } else {
                attack_in(
                    worlds,
                    &t.file,
                    &config.evaluation,
                    epsilons,
                    config.seed,
                    recorder.as_mut(),
                    &mut on_row,
                )?
            };
            Ok((t, rows))
        });
    match recorder {
        Some(r) => {
            let finished = r.finish_message(outcome.as_ref().err().map(|e| e.to_string()));
            let (mut trained, rows) = outcome?;
            trained.log = Some(finished?);
            Ok((trained, rows))
        }
        None => outcome,
    }
}

/// The PPO settings of the agent being trained: `[ppo]`, with `[a_ppo]`'s objective and
/// regulariser (radius `radius`) for the regularised algorithms.
fn protagonist_config(config: &RlConfig, radius: &[f64]) -> PpoConfig {
    if config.algorithm.is_regularized() {
        PpoConfig {
            objective: config.a_ppo.objective,
            regularizer: Some(Regularizer {
                radius: radius.to_vec(),
                weight: config.a_ppo.weight,
                steps: config.a_ppo.steps,
                ramp: config.a_ppo.ramp,
            }),
            ..config.ppo.clone()
        }
    } else {
        config.ppo.clone()
    }
}

fn train_logged(
    worlds: &dyn Worlds,
    config: &RlConfig,
    mut recorder: Option<&mut Recorder>,
    progress: &mut dyn FnMut(&RlIteration) -> rfx_core::Result<()>,
    start: Instant,
) -> Result<Trained> {
    let sigma = random_std(worlds, config.evaluation.std_episodes, config.seed)?;
    let radius: Vec<f64> = sigma.iter().map(|s| config.epsilon * s).collect();
    let task = worlds.reward();
    let space = worlds.actions();
    let dt = worlds.make(1, None)?.first().map_or(1.0, |w| w.dt());
    let mut history = Vec::new();
    let mut emit = |m: RlIteration| -> rfx_core::Result<()> {
        if let Some(r) = recorder.as_deref_mut() {
            r.record_rl_iteration(m.steps as f64 * dt, &m)?;
        }
        progress(&m)?;
        history.push(m);
        Ok(())
    };
    let noise = (config.noise > 0.0).then(|| ObservationNoise::new(sigma.clone(), config.noise));
    let ppo_env = |n: usize| -> Result<TaskEnv<'_>> {
        let worlds = VecEnv::new(
            worlds.make(n, noise.as_ref())?,
            worlds.episode_steps(),
            derive(config.seed, 11),
        )?;
        Ok(TaskEnv::new(worlds, task.as_ref(), space.clone())?)
    };
    let agent = match config.algorithm {
        Algorithm::Ppo | Algorithm::APpo => {
            let ppo_config = protagonist_config(config, &radius);
            let mut tenv = ppo_env(ppo_config.envs)?;
            let (agent, _) = ppo::train(
                ppo_config,
                &mut tenv,
                space.clone(),
                config.steps,
                config.seed,
                |it, _| emit(ppo_message("agent", it)),
            )?;
            SavedAgent::Ppo(agent)
        }
        Algorithm::APpoBlackBox | Algorithm::APpoBlackBoxSa => {
            let make = |n: usize| -> rfx_core::Result<Vec<Box<dyn rfx_core::System>>> {
                worlds.make(n, noise.as_ref()).map_err(|e| {
                    rfx_core::Error::invalid("rl environment", worlds.label(), e.to_string())
                })
            };
            let trained = attack::train_alternating(
                protagonist_config(config, &radius),
                &config.alternation,
                &make,
                task.as_ref(),
                space.clone(),
                worlds.episode_steps(),
                radius.clone(),
                config.steps,
                config.seed,
                |who, it| {
                    let name = match who {
                        Learner::Protagonist => "protagonist",
                        Learner::Adversary => "adversary",
                    };
                    emit(ppo_message(name, it))
                },
            )?;
            SavedAgent::Ppo(trained.agent)
        }
        Algorithm::Dqn | Algorithm::Ddqn => {
            let dqn_config = dqn_config(config);
            let mut tenv = ppo_env(dqn_config.envs)?;
            let mut count = 0u64;
            let (agent, _) = dqn::train(
                dqn_config,
                &mut tenv,
                space.clone(),
                config.steps,
                2048,
                config.seed,
                |r, _| {
                    count += 1;
                    emit(dqn_message(r, count))
                },
            )?;
            SavedAgent::Q(agent)
        }
    };
    let file = AgentFile::new(config.clone(), sigma, agent);
    let nominal = evaluate_one(
        worlds,
        &file,
        &config.evaluation,
        &Attack::none(file.observation_std.len()),
        0.0,
        config.seed,
    )?;
    if let Some(r) = recorder {
        r.record_rl_evaluation(&nominal.message())?;
    }
    Ok(Trained {
        file,
        history,
        nominal,
        seconds: start.elapsed().as_secs_f64(),
        log: None,
    })
}

fn evaluate_one(
    worlds: &dyn Worlds,
    file: &AgentFile,
    eval: &EvalSettings,
    attack: &Attack<'_>,
    epsilon: f64,
    seed: u64,
) -> Result<AttackRow> {
    let e = attack::evaluate(
        file.agent.as_agent(),
        worlds.make(eval.episodes, None)?,
        worlds.reward().as_ref(),
        worlds.episode_steps(),
        derive(seed, 0xE7A1),
        attack,
    )?;
    Ok(AttackRow::new(
        &file.config,
        epsilon,
        attack.kind,
        attack.p_attack,
        e.returns,
    ))
}

/// The agent's unattacked returns and its returns under each of `eval.attacks` at each of
/// `epsilons`, evaluated from `seed`; each row goes to `log` (when given) and to
/// `progress`. The learned attack first trains an adversary against the frozen agent for
/// `eval.adversary_steps` steps, with the agent's `alternation.adversary` settings.
pub fn attack(
    file: &AgentFile,
    eval: &EvalSettings,
    epsilons: &[f64],
    seed: u64,
    log: Option<&mut Recorder>,
    progress: impl FnMut(&AttackRow) -> rfx_core::Result<()>,
) -> Result<Vec<AttackRow>> {
    attack_in(&file.config.env, file, eval, epsilons, seed, log, progress)
}

/// [`attack`] in `worlds` (a front end's environment) rather than the agent's built-in one.
pub fn attack_in(
    worlds: &dyn Worlds,
    file: &AgentFile,
    eval: &EvalSettings,
    epsilons: &[f64],
    seed: u64,
    mut log: Option<&mut Recorder>,
    mut progress: impl FnMut(&AttackRow) -> rfx_core::Result<()>,
) -> Result<Vec<AttackRow>> {
    let mut checked = file.config.clone();
    checked.evaluation = eval.clone();
    // No radii is a valid request (only the unattacked returns); the ones given are checked.
    if !epsilons.is_empty() {
        checked.evaluation.epsilons = epsilons.to_vec();
    }
    checked.validate_in(worlds)?;
    let d = file.observation_std.len();
    let mut rows = Vec::new();
    let mut emit = |row: AttackRow, rows: &mut Vec<AttackRow>| -> Result<()> {
        if let Some(r) = log.as_deref_mut() {
            r.record_rl_evaluation(&row.message())?;
        }
        progress(&row)?;
        rows.push(row);
        Ok(())
    };
    let nominal = evaluate_one(worlds, file, eval, &Attack::none(d), 0.0, seed)?;
    emit(nominal, &mut rows)?;
    for &epsilon in epsilons {
        let radius: Vec<f64> = file.observation_std.iter().map(|s| epsilon * s).collect();
        for &kind in &eval.attacks {
            let adversary = if kind == AttackKind::Learned {
                let adv_config = file.config.alternation.adversary.clone();
                let (policy, _) = attack::train_adversary(
                    file.agent.as_agent(),
                    worlds.make(adv_config.envs, None)?,
                    worlds.reward().as_ref(),
                    worlds.episode_steps(),
                    radius.clone(),
                    eval.p_attack,
                    adv_config,
                    eval.adversary_steps,
                    derive(seed, 0xAD5),
                    |_, _| Ok(()),
                )?;
                Some(policy)
            } else {
                None
            };
            let a = Attack {
                kind,
                radius: radius.clone(),
                steps: eval.attack_steps,
                p_attack: eval.p_attack,
                adversary: adversary.as_ref(),
            };
            let row = evaluate_one(worlds, file, eval, &a, epsilon, seed)?;
            emit(row, &mut rows)?;
        }
    }
    Ok(rows)
}

/// Attack rows as a text table.
pub fn attack_table(rows: &[AttackRow]) -> String {
    use std::fmt::Write as _;
    let mut out = format!(
        "{:<9} {:>5} {:>6} {:<10} {:>8} {:>9} {:>8}\n",
        "algorithm", "seed", "ε", "attack", "p_attack", "mean", "std"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<9} {:>5} {:>6} {:<10} {:>8} {:>9.1} {:>8.1}",
            r.algorithm.name(),
            r.seed,
            r.epsilon,
            r.attack.name(),
            r.p_attack,
            r.mean,
            r.std
        );
    }
    out
}
