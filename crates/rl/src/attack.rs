//! Observation attacks: an adversary moves what the agent observes inside the ball
//! `B(s) = {s̄ : |s̄_j − s_j| ≤ radius_j}` while the system moves from the true state.
//!
//! - [`AttackKind::Random`]: uniform in the ball;
//! - [`AttackKind::Critic`]: the point that minimises the agent's own value, by projected
//!   sign-gradient descent;
//! - [`AttackKind::Divergence`]: the point that maximises `KL(π(·|s) ‖ π(·|s̄))` (the
//!   policy-divergence or MAD attack), by projected sign-gradient ascent;
//! - [`AttackKind::Learned`]: a policy trained by PPO on the negated reward against the frozen
//!   agent ([`train_adversary`]), which sees only the observations.
//!
//! At each step each world is attacked with probability `p_attack`. [`evaluate`] runs one
//! deterministic episode per world under an attack; [`AttackedEnv`] is the protagonist's
//! world under a learned adversary during training, [`AdversaryEnv`] the adversary's world
//! with the frozen agent inside.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::env::{ActionSpace, Environment, TaskEnv, VecEnv, VecStep};
use crate::policy::{Agent, Policy, PpoAgent};
use crate::ppo::{self, Iteration, PpoConfig};
use crate::robust::Evaluation;
use rfx_core::error::{Error, Result, check_finite};
use rfx_core::seed::derive;
use rfx_core::system::System;
use rfx_core::task::Task;

rfx_core::name_enum! {
    /// How an attack chooses the perturbed observation.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum AttackKind as "attack" {
        /// No perturbation.
        None => "none",
        /// Uniform in the ball.
        Random => "random",
        /// Minimise the agent's value.
        Critic => "critic",
        /// Maximise the divergence of the agent's action distribution.
        Divergence => "divergence" | "mad",
        /// A trained adversary policy.
        Learned => "learned",
    }
}

/// An attack: its kind, the ball, the gradient steps, how often it strikes and, for
/// [`AttackKind::Learned`], the adversary.
#[derive(Debug, Clone)]
pub struct Attack<'a> {
    /// The kind.
    pub kind: AttackKind,
    /// Half-width of the ball per observation dimension (raw units).
    pub radius: Vec<f64>,
    /// Gradient steps of the critic and divergence attacks.
    pub steps: usize,
    /// Probability that a world's observation is attacked at a step.
    pub p_attack: f64,
    /// The adversary of a learned attack.
    pub adversary: Option<&'a Policy>,
}

impl<'a> Attack<'a> {
    /// No attack.
    pub fn none(observation_dim: usize) -> Attack<'a> {
        Attack {
            kind: AttackKind::None,
            radius: vec![0.0; observation_dim],
            steps: 0,
            p_attack: 0.0,
            adversary: None,
        }
    }

    /// Checks the attack against an observation size.
    pub fn validate(&self, observation_dim: usize) -> Result<()> {
        check_radius(&self.radius, observation_dim)?;
        check_probability(self.p_attack)?;
        if matches!(self.kind, AttackKind::Critic | AttackKind::Divergence) && self.steps == 0 {
            return Err(Error::invalid(
                "attack steps",
                0,
                "at least 1 for a gradient attack",
            ));
        }
        match (self.kind, self.adversary) {
            (AttackKind::Learned, None) => Err(Error::invalid(
                "learned attack",
                "no adversary",
                "an adversary policy (train one with train_adversary)",
            )),
            (AttackKind::Learned, Some(adv)) => check_adversary(adv, observation_dim),
            _ => Ok(()),
        }
    }
}

fn check_radius(radius: &[f64], observation_dim: usize) -> Result<()> {
    if radius.len() != observation_dim {
        return Err(Error::Dimension {
            what: "attack radius (one per observation dimension)",
            expected: observation_dim,
            got: radius.len(),
        });
    }
    for (j, r) in radius.iter().enumerate() {
        if !r.is_finite() || *r < 0.0 {
            return Err(Error::invalid(
                format!("attack radius[{j}]"),
                r,
                "a finite number ≥ 0 (ε times the observation's std)",
            ));
        }
    }
    Ok(())
}

fn check_probability(p: f64) -> Result<()> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(Error::invalid("p_attack", p, "a probability in [0, 1]"))
    }
}

fn check_adversary(adversary: &Policy, observation_dim: usize) -> Result<()> {
    if adversary.observation_dim() != observation_dim
        || *adversary.space()
            != (ActionSpace::Continuous {
                dim: observation_dim,
            })
    {
        return Err(Error::invalid(
            "adversary",
            format!(
                "a policy on {} observations with {} actions",
                adversary.observation_dim(),
                adversary.space().net_outputs()
            ),
            format!("{observation_dim} observations and {observation_dim} continuous actions"),
        ));
    }
    Ok(())
}

/// The observations `agent` sees under `attack` (rows × dim, raw units). Each row draws
/// whether it is attacked first, then the attack's own random numbers, from `rng`.
pub fn perturb(
    agent: &dyn Agent,
    attack: &Attack<'_>,
    observations: &[f64],
    rows: usize,
    rng: &mut StdRng,
) -> Result<Vec<f64>> {
    let d = attack.radius.len();
    check_finite("observations to attack", observations, rows * d)?;
    let struck: Vec<bool> = (0..rows)
        .map(|_| rng.random::<f64>() < attack.p_attack)
        .collect();
    if attack.kind == AttackKind::None || !struck.contains(&true) {
        return Ok(observations.to_vec());
    }
    let r = &attack.radius;
    let start: Vec<f64> = observations
        .iter()
        .enumerate()
        .map(|(i, x)| x + rng.random_range(-1.0..=1.0) * r[i % d])
        .collect();
    let attacked = match attack.kind {
        AttackKind::None => observations.to_vec(),
        AttackKind::Random => start,
        AttackKind::Divergence => {
            let clean = agent.outputs(observations, rows)?;
            sign_gradient(observations, start, r, attack.steps, 1.0, |x| {
                Ok(agent.divergence(&clean, x, rows)?.1)
            })?
        }
        AttackKind::Critic => sign_gradient(observations, start, r, attack.steps, -1.0, |x| {
            Ok(agent.value(x, rows)?.1)
        })?,
        AttackKind::Learned => {
            let adversary = attack.adversary.ok_or_else(|| {
                Error::invalid("learned attack", "no adversary", "an adversary policy")
            })?;
            let a = adversary.act(observations, rows)?;
            shift(observations, &a, r)
        }
    };
    let mut out = observations.to_vec();
    for (i, hit) in struck.iter().enumerate() {
        if *hit {
            out[i * d..(i + 1) * d].copy_from_slice(&attacked[i * d..(i + 1) * d]);
        }
    }
    Ok(out)
}

/// `observations + radius ∘ clip(actions, −1, 1)`.
fn shift(observations: &[f64], actions: &[f64], radius: &[f64]) -> Vec<f64> {
    let d = radius.len();
    observations
        .iter()
        .zip(actions)
        .enumerate()
        .map(|(i, (x, a))| x + radius[i % d] * a.clamp(-1.0, 1.0))
        .collect()
}

/// `steps` projected sign-gradient steps of size 2.5 r / steps on `x` in the ball around
/// `centre`, ascending (`direction` 1) or descending (−1) the function whose gradient
/// `grad` gives.
fn sign_gradient(
    centre: &[f64],
    mut x: Vec<f64>,
    radius: &[f64],
    steps: usize,
    direction: f64,
    grad: impl Fn(&[f64]) -> Result<Vec<f64>>,
) -> Result<Vec<f64>> {
    let d = radius.len();
    for _ in 0..steps {
        let g = grad(&x)?;
        for (i, (xi, gi)) in x.iter_mut().zip(&g).enumerate() {
            let r = radius[i % d];
            let c = centre[i];
            *xi = (*xi + direction * 2.5 * r / steps as f64 * gi.signum()).clamp(c - r, c + r);
        }
    }
    Ok(x)
}

/// One deterministic episode of `agent` per world (at most `horizon` steps) under `attack`,
/// rewarded by `task` on the true states; world `i` starts from `derive(derive(seed, i), 0)`.
pub fn evaluate(
    agent: &dyn Agent,
    worlds: Vec<Box<dyn System>>,
    task: &dyn Task,
    horizon: usize,
    seed: u64,
    attack: &Attack<'_>,
) -> Result<Evaluation> {
    let d = agent.observation_dim();
    attack.validate(d)?;
    let env = VecEnv::new(worlds, horizon, seed)?;
    let mut env = TaskEnv::new(env, task, agent.space().clone())?;
    if env.observation_dim() != d {
        return Err(Error::Dimension {
            what: "agent observations",
            expected: env.observation_dim(),
            got: d,
        });
    }
    let n = env.len();
    let mut rng = StdRng::seed_from_u64(derive(seed, 0xA77A));
    let mut returns: Vec<Option<f64>> = vec![None; n];
    while returns.iter().any(Option::is_none) {
        let seen = perturb(agent, attack, env.observations(), n, &mut rng)?;
        let actions = agent.act(&seen, n)?;
        let step = env.step(&actions)?;
        for e in step.ended {
            returns[e.world].get_or_insert(e.reward);
        }
    }
    Ok(Evaluation::from_returns(
        returns.into_iter().flatten().collect(),
    ))
}

/// The protagonist's worlds under a learned adversary: what the learner sees is perturbed by
/// the adversary's deterministic action with probability `p_attack`.
pub struct AttackedEnv<'t> {
    inner: TaskEnv<'t>,
    adversary: Policy,
    radius: Vec<f64>,
    p_attack: f64,
    rng: StdRng,
    seen: Vec<f64>,
}

impl<'t> AttackedEnv<'t> {
    /// Wraps `inner`; the adversary acts on its true observations.
    pub fn new(
        inner: TaskEnv<'t>,
        adversary: Policy,
        radius: Vec<f64>,
        p_attack: f64,
        seed: u64,
    ) -> Result<AttackedEnv<'t>> {
        let d = inner.observation_dim();
        check_radius(&radius, d)?;
        check_probability(p_attack)?;
        check_adversary(&adversary, d)?;
        let mut env = AttackedEnv {
            inner,
            adversary,
            radius,
            p_attack,
            rng: StdRng::seed_from_u64(seed),
            seen: Vec::new(),
        };
        env.seen = env.attack_now()?;
        Ok(env)
    }

    /// Replaces the adversary (between the phases of alternating training).
    pub fn set_adversary(&mut self, adversary: Policy) -> Result<()> {
        check_adversary(&adversary, self.inner.observation_dim())?;
        self.adversary = adversary;
        self.seen = self.attack_now()?;
        Ok(())
    }

    fn attack_now(&mut self) -> Result<Vec<f64>> {
        let n = self.inner.len();
        let obs = self.inner.observations();
        let struck: Vec<bool> = (0..n)
            .map(|_| self.rng.random::<f64>() < self.p_attack)
            .collect();
        let moved = shift(obs, &self.adversary.act(obs, n)?, &self.radius);
        let d = self.radius.len();
        let mut out = obs.to_vec();
        for (i, hit) in struck.iter().enumerate() {
            if *hit {
                out[i * d..(i + 1) * d].copy_from_slice(&moved[i * d..(i + 1) * d]);
            }
        }
        Ok(out)
    }
}

impl Environment for AttackedEnv<'_> {
    fn len(&self) -> usize {
        self.inner.len()
    }
    fn observation_dim(&self) -> usize {
        self.inner.observation_dim()
    }
    fn observations(&self) -> &[f64] {
        &self.seen
    }
    fn step(&mut self, policy_actions: &[f64]) -> Result<VecStep> {
        let step = self.inner.step(policy_actions)?;
        self.seen = self.attack_now()?;
        Ok(step)
    }
}

/// The adversary's worlds: the adversary sees the true observation, its action in
/// `[−1, 1]^d` moves the agent's observation by `radius ∘ action` (with probability
/// `p_attack`), the frozen agent acts deterministically, and the adversary earns the negated
/// reward.
pub struct AdversaryEnv<'t, 'a> {
    inner: TaskEnv<'t>,
    agent: &'a dyn Agent,
    radius: Vec<f64>,
    p_attack: f64,
    rng: StdRng,
}

impl<'t, 'a> AdversaryEnv<'t, 'a> {
    /// Wraps `inner` around the frozen `agent`.
    pub fn new(
        inner: TaskEnv<'t>,
        agent: &'a dyn Agent,
        radius: Vec<f64>,
        p_attack: f64,
        seed: u64,
    ) -> Result<AdversaryEnv<'t, 'a>> {
        check_radius(&radius, inner.observation_dim())?;
        check_probability(p_attack)?;
        if agent.observation_dim() != inner.observation_dim() {
            return Err(Error::Dimension {
                what: "frozen agent's observations",
                expected: inner.observation_dim(),
                got: agent.observation_dim(),
            });
        }
        Ok(AdversaryEnv {
            inner,
            agent,
            radius,
            p_attack,
            rng: StdRng::seed_from_u64(seed),
        })
    }
}

impl<'t> AdversaryEnv<'t, '_> {
    /// The worlds back, to reuse them in the adversary's next phase.
    pub fn into_inner(self) -> TaskEnv<'t> {
        self.inner
    }
}

impl Environment for AdversaryEnv<'_, '_> {
    fn len(&self) -> usize {
        self.inner.len()
    }
    fn observation_dim(&self) -> usize {
        self.inner.observation_dim()
    }
    fn observations(&self) -> &[f64] {
        self.inner.observations()
    }
    fn step(&mut self, policy_actions: &[f64]) -> Result<VecStep> {
        let n = self.inner.len();
        let d = self.radius.len();
        check_finite("adversary actions", policy_actions, n * d)?;
        let obs = self.inner.observations();
        let moved = shift(obs, policy_actions, &self.radius);
        let mut seen = obs.to_vec();
        for i in 0..n {
            if self.rng.random::<f64>() < self.p_attack {
                seen[i * d..(i + 1) * d].copy_from_slice(&moved[i * d..(i + 1) * d]);
            }
        }
        let actions = self.agent.act(&seen, n)?;
        let mut step = self.inner.step(&actions)?;
        for r in &mut step.rewards {
            *r = -*r;
        }
        for e in &mut step.ended {
            e.reward = -e.reward;
        }
        Ok(step)
    }
}

/// The adversary's PPO defaults: a Gaussian policy starting at std 1, so that its first
/// perturbations often reach the ball's faces (at std 0.6 it learned less in the same steps
/// against the test agent of `rl_ppo`).
pub fn adversary_config(envs: usize) -> PpoConfig {
    PpoConfig {
        envs,
        init_log_std: 0.0,
        entropy_coef: 0.0,
        ..PpoConfig::default()
    }
}

/// Trains an adversary by PPO against the frozen `agent` for `total_steps` steps in
/// `worlds` (one per adversary world, `config.envs` of them).
#[allow(clippy::too_many_arguments)]
pub fn train_adversary(
    agent: &dyn Agent,
    worlds: Vec<Box<dyn System>>,
    task: &dyn Task,
    horizon: usize,
    radius: Vec<f64>,
    p_attack: f64,
    config: PpoConfig,
    total_steps: u64,
    seed: u64,
    on_iteration: impl FnMut(&Iteration, &PpoAgent) -> Result<()>,
) -> Result<(Policy, Vec<Iteration>)> {
    let d = agent.observation_dim();
    check_radius(&radius, d)?;
    config.validate(d)?;
    let env = VecEnv::new(worlds, horizon, derive(seed, 1))?;
    let inner = TaskEnv::new(env, task, agent.space().clone())?;
    let mut env = AdversaryEnv::new(inner, agent, radius, p_attack, derive(seed, 2))?;
    let space = ActionSpace::continuous(d)?;
    let (adversary, history) = ppo::train(
        config,
        &mut env,
        space,
        total_steps,
        derive(seed, 3),
        on_iteration,
    )?;
    Ok((adversary.policy, history))
}

/// Black-box A-PPO's schedule: the protagonist and a learned adversary trained in turn.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Alternation {
    /// Protagonist iterations per phase.
    pub protagonist_iterations: usize,
    /// Adversary iterations per phase.
    pub adversary_iterations: usize,
    /// Probability that an observation is attacked at a step, in both phases.
    pub p_attack: f64,
    /// The adversary's PPO settings (`envs` must equal the protagonist's).
    pub adversary: PpoConfig,
}

impl Default for Alternation {
    fn default() -> Self {
        Alternation {
            protagonist_iterations: 5,
            adversary_iterations: 5,
            p_attack: 1.0,
            adversary: adversary_config(8),
        }
    }
}

/// Who an iteration of [`train_alternating`] trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Learner {
    /// The agent.
    Protagonist,
    /// The adversary.
    Adversary,
}

/// What [`train_alternating`] returns.
#[derive(Debug, Clone)]
pub struct Alternated {
    /// The protagonist.
    pub agent: PpoAgent,
    /// The last adversary.
    pub adversary: Policy,
    /// Every iteration of both, in order.
    pub history: Vec<(Learner, Iteration)>,
}

/// Trains a protagonist (PPO, with A-PPO's regulariser if `protagonist` has one) against a
/// learned observation adversary, alternating phases as in the source document's algorithm
/// (and ATLA): the protagonist learns under the current adversary's attacks, then the
/// adversary learns against the frozen protagonist, for at least `total_steps` protagonist
/// steps. `make_worlds(n)` builds `n` fresh worlds (called twice: one set per learner).
#[allow(clippy::too_many_arguments)]
pub fn train_alternating(
    protagonist: PpoConfig,
    schedule: &Alternation,
    make_worlds: &dyn Fn(usize) -> Result<Vec<Box<dyn System>>>,
    task: &dyn Task,
    space: ActionSpace,
    horizon: usize,
    radius: Vec<f64>,
    total_steps: u64,
    seed: u64,
    mut on_iteration: impl FnMut(Learner, &Iteration) -> Result<()>,
) -> Result<Alternated> {
    let n = protagonist.envs;
    if schedule.adversary.envs != n {
        return Err(Error::invalid(
            "adversary envs",
            schedule.adversary.envs,
            format!("the protagonist's {n} worlds"),
        ));
    }
    if schedule.protagonist_iterations == 0 || schedule.adversary_iterations == 0 {
        return Err(Error::invalid(
            "alternation iterations",
            format!(
                "{}/{}",
                schedule.protagonist_iterations, schedule.adversary_iterations
            ),
            "at least 1 of each per phase",
        ));
    }
    check_probability(schedule.p_attack)?;
    let first = make_worlds(n)?;
    let d = first
        .first()
        .map(|s| s.observation_dim())
        .ok_or_else(|| Error::invalid("worlds", 0, "at least one"))?;
    check_radius(&radius, d)?;
    protagonist.validate(d)?;
    schedule.adversary.validate(d)?;
    let mut hero = ppo::Ppo::new(protagonist, d, space.clone(), derive(seed, 1))?;
    let mut villain = ppo::Ppo::new(
        schedule.adversary.clone(),
        d,
        ActionSpace::continuous(d)?,
        derive(seed, 2),
    )?;
    let env = TaskEnv::new(
        VecEnv::new(first, horizon, derive(seed, 3))?,
        task,
        space.clone(),
    )?;
    let mut hero_env = AttackedEnv::new(
        env,
        villain.agent().policy.clone(),
        radius.clone(),
        schedule.p_attack,
        derive(seed, 4),
    )?;
    let mut villain_inner = Some(TaskEnv::new(
        VecEnv::new(make_worlds(n)?, horizon, derive(seed, 5))?,
        task,
        space,
    )?);
    let per = hero.config().rollout_len() as u64;
    let iterations = total_steps.div_ceil(per).max(1);
    let mut history = Vec::new();
    let mut done = 0u64;
    let mut phase = 0u64;
    while done < iterations {
        for _ in 0..schedule.protagonist_iterations {
            if done >= iterations {
                break;
            }
            let it = hero.iterate(&mut hero_env, 1.0 - done as f64 / iterations as f64)?;
            on_iteration(Learner::Protagonist, &it)?;
            history.push((Learner::Protagonist, it));
            done += 1;
        }
        if done >= iterations {
            break;
        }
        let frozen = hero.agent().clone();
        let inner = villain_inner
            .take()
            .ok_or_else(|| Error::invalid("adversary worlds", "missing", "kept between phases"))?;
        let mut villain_env = AdversaryEnv::new(
            inner,
            &frozen,
            radius.clone(),
            schedule.p_attack,
            derive(seed, 100 + phase),
        )?;
        for _ in 0..schedule.adversary_iterations {
            let it = villain.iterate(&mut villain_env, 1.0)?;
            on_iteration(Learner::Adversary, &it)?;
            history.push((Learner::Adversary, it));
        }
        villain_inner = Some(villain_env.into_inner());
        hero_env.set_adversary(villain.agent().policy.clone())?;
        phase += 1;
    }
    Ok(Alternated {
        agent: hero.agent().clone(),
        adversary: villain.agent().policy.clone(),
        history,
    })
}
