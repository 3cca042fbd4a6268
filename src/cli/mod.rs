//! The `rfx` command line tool: argument parsing ([`Cli`]) and the commands, on the
//! application layer ([`rfx_lab`]). Terminal output (tables, the progress bar) lives here.

mod interrupt;
mod progress;
mod run;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use rfx_core::explore::CheckedExplorerConfig;
use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy;
use rfx_lab::preset::{Preset, explorer_settings};
use rfx_lab::session::LogTarget;
use rfx_lab::settings::Layer;
use rfx_lab::simulate::Policy;
use rfx_sim::EnvKind;

use crate as rfx;

pub use interrupt::Interrupt;
pub use progress::{Progress, RlProgress};
pub use run::run;

/// rfx: reward-free exploration of dynamical systems.
///
/// rfx chooses where to collect data on a system with unknown dynamics so that the learned
/// model is accurate everywhere the system can reach; any task is then solved zero-shot.
#[derive(Parser)]
#[command(name = "rfx", version)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Subcommand)]
pub enum Command {
    /// Roll a built-in system out under a fixed policy and print a summary.
    #[command(allow_negative_numbers = true)]
    Simulate {
        /// The system: pendulum, cartpole or arm.
        #[arg(long, default_value = "pendulum")]
        env: EnvKind,
        /// The policy: random (uniform actions) or zero.
        #[arg(long, default_value = "random")]
        policy: Policy,
        /// Number of steps in total.
        #[arg(long, default_value_t = 1000, value_parser = unsigned::<usize>)]
        steps: usize,
        /// Steps per episode (a new episode also starts after a termination).
        #[arg(long, default_value_t = 200, value_parser = unsigned::<usize>)]
        episode_length: usize,
        /// Seed of every random draw (start states, noise, the random policy).
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        seed: u64,
        /// Print every N-th step as a table row (0: summary only).
        #[arg(long, default_value_t = 0, value_parser = unsigned::<usize>)]
        print_every: usize,
    },
    /// Explore a built-in system with one strategy and report the per-episode metrics.
    ///
    /// Settings come from the built-in preset, then from `--config FILE.toml` (any subset of
    /// the fields `--print-config` shows), then from the flags given.
    #[command(allow_negative_numbers = true)]
    Explore {
        /// The system, model, episode counts, config file and log.
        #[command(flatten)]
        settings: Settings,
        /// opax, orx, mean, pets, random or hucrl [default: opax].
        #[arg(long)]
        strategy: Option<Strategy>,
        /// Seed of the run [default: 0].
        #[arg(long, value_parser = unsigned::<u64>)]
        seed: Option<u64>,
        /// Print the effective settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// Write the per-episode metrics here (.json or .csv).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run several strategies over several seeds, write their metrics and print a summary.
    ///
    /// Every run uses the same settings (preset, then `--config`, then flags) except its
    /// strategy and seed; the exploration task goes to the task-planning strategies (hucrl)
    /// only. The metrics file is rewritten after every run, so an interrupted
    /// comparison keeps the runs it finished.
    #[command(allow_negative_numbers = true)]
    Compare {
        /// The system, model, episode counts, config file and log.
        #[command(flatten)]
        settings: Settings,
        /// Comma-separated strategies.
        #[arg(
            long,
            default_value = "opax,orx,mean,pets,random",
            value_delimiter = ','
        )]
        strategies: Vec<Strategy>,
        /// How many seeds: `--first-seed` … `--first-seed` + N − 1.
        #[arg(long, default_value_t = 3, value_parser = unsigned::<u64>)]
        seeds: u64,
        /// The first seed, to extend an earlier study with new seeds.
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        first_seed: u64,
        /// Where to write the metrics (.json or .csv).
        #[arg(long, default_value = "compare.csv")]
        out: PathBuf,
    },
    /// Robustness of policies found by derivative-free search on the balance cart-pole:
    /// `noise` (the observation-noise table φ), `sweep` (return as the pole's length or mass
    /// is scaled), `adversary` (average against worst-case return), `model` (RH-UCRL and its
    /// baselines searched on a learned model of the disturbed cart-pole, judged on the true one).
    #[command(allow_negative_numbers = true)]
    Robust {
        /// The experiment: noise, sweep, adversary or model.
        experiment: rfx::lab::robust::Experiment,
        /// Settings (TOML, any subset of the fields `--print-config` shows).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Comma-separated search methods: ars, cem, ga (for `model`, the agent's).
        #[arg(long, default_value = "ars,cem,ga", value_delimiter = ',')]
        methods: Vec<rfx::rl::robust::SearchMethod>,
        /// How many seeds: `--first-seed` … `--first-seed` + N − 1.
        #[arg(long, default_value_t = 3, value_parser = unsigned::<u64>)]
        seeds: u64,
        /// The first seed, to extend an earlier study with new seeds.
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        first_seed: u64,
        /// Where to write every result: JSON, or CSV (one row per value) for a `.csv` path.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// `model` only: write each seed's exploration and its results to the MCAP run log
        /// `DIR/model_seed{N}.mcap` (read with `rfx inspect`).
        #[arg(long, value_name = "DIR")]
        log: Option<PathBuf>,
    },
    /// Model-free robust RL: PPO, A-PPO (the state-adversarial regulariser), black-box A-PPO
    /// (against a learned observation adversary), DQN and Double DQN; observation attacks on
    /// trained agents; the SA-PPO protocol over many seeds.
    Rl {
        /// train, attack or compare.
        #[command(subcommand)]
        command: RlCommand,
    },
    /// Print a run log's outcome, settings, per-episode metrics, results and channel statistics.
    Inspect {
        /// The MCAP file (or, with --recover, a crashed run's NAME or NAME.part).
        path: PathBuf,
        /// Read every complete chunk of an unfinished or damaged file.
        #[arg(long)]
        recover: bool,
        /// Print only where the run's time went, per episode: planning, fitting, evaluating
        /// σ, the zero-shot tasks, logging and the rest.
        #[arg(long)]
        timing: bool,
    },
}

/// The commands of `rfx rl`.
#[derive(Subcommand)]
pub enum RlCommand {
    /// Train an agent, save it, and evaluate it unattacked (and under attack with
    /// `--attack-epsilons`); the run log holds every iteration and the returns.
    #[command(allow_negative_numbers = true)]
    Train {
        /// The settings.
        #[command(flatten)]
        settings: RlSettings,
        /// Where to save the trained agent (.json), for `rfx rl attack` and `rfx.rl.load`.
        #[arg(long, default_value = "agent.json")]
        out: PathBuf,
        /// Also attack the trained agent at these radii, into the same log.
        #[arg(long, value_delimiter = ',')]
        attack_epsilons: Vec<f64>,
        /// Where to write the MCAP run log [default: runs/ with a dated name].
        #[arg(long)]
        log: Option<PathBuf>,
        /// Write no run log.
        #[arg(long, conflicts_with = "log")]
        no_log: bool,
        /// Print the settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
    },
    /// Attack a saved agent: its unattacked returns and its returns under each attack at each ε.
    #[command(allow_negative_numbers = true)]
    Attack {
        /// The agent file `rfx rl train --out` wrote.
        agent: PathBuf,
        /// Radii, in units of each observation's std under a random policy
        /// [default: the agent's evaluation settings].
        #[arg(long, value_delimiter = ',')]
        epsilons: Vec<f64>,
        /// Comma-separated attacks: random, critic, divergence, learned [default: all four].
        #[arg(long, value_delimiter = ',')]
        attacks: Vec<rfx_rl::attack::AttackKind>,
        /// Episodes per evaluation [default: the agent's evaluation settings].
        #[arg(long, value_parser = unsigned::<usize>)]
        episodes: Option<usize>,
        /// Training steps of the learned adversary [default: the agent's settings].
        #[arg(long, value_parser = unsigned::<u64>)]
        adversary_steps: Option<u64>,
        /// Probability of an attack at each step [default: the agent's settings].
        #[arg(long)]
        p_attack: Option<f64>,
        /// The evaluation seed.
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        seed: u64,
        /// Where to write the rows (.json or .csv).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the returns to this MCAP log.
        #[arg(long)]
        log: Option<PathBuf>,
    },
    /// The SA-PPO protocol: train every algorithm with every seed, attack each agent with
    /// every attack, and report medians of the nominal and strongest-attack returns.
    #[command(allow_negative_numbers = true)]
    Compare {
        /// The settings (the algorithm and seed are set per run).
        #[command(flatten)]
        settings: RlSettings,
        /// Comma-separated algorithms: ppo, a-ppo, a-ppo-bb, a-ppo-bb-sa, dqn, ddqn.
        #[arg(long, default_value = "ppo,a-ppo,dqn,ddqn", value_delimiter = ',')]
        algorithms: Vec<rfx::lab::rl::Algorithm>,
        /// How many seeds: `--first-seed` … `--first-seed` + N − 1.
        #[arg(long, default_value_t = 11, value_parser = unsigned::<u64>)]
        seeds: u64,
        /// The first seed.
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        first_seed: u64,
        /// Black-box A-PPO's training attack probabilities, one run each
        /// [default: the settings' alternation.p_attack].
        #[arg(long, value_delimiter = ',')]
        p_attack: Vec<f64>,
        /// Where to write every row (.json or .csv).
        #[arg(long, default_value = "rl_compare.csv")]
        out: PathBuf,
        /// A directory for one dated MCAP log per training run.
        #[arg(long)]
        log: Option<PathBuf>,
    },
    /// The observation-noise experiment (φ table) for learned agents: per algorithm and seed,
    /// one agent per training noise level, each tested at every level.
    #[command(allow_negative_numbers = true)]
    Noise {
        /// The settings (the algorithm, seed and noise are set per run).
        #[command(flatten)]
        settings: RlSettings,
        /// Comma-separated algorithms: ppo, a-ppo, a-ppo-bb, a-ppo-bb-sa, dqn, ddqn.
        #[arg(long, default_value = "ppo,a-ppo", value_delimiter = ',')]
        algorithms: Vec<rfx::lab::rl::Algorithm>,
        /// How many seeds: `--first-seed` … `--first-seed` + N − 1.
        #[arg(long, default_value_t = 3, value_parser = unsigned::<u64>)]
        seeds: u64,
        /// The first seed.
        #[arg(long, default_value_t = 0, value_parser = unsigned::<u64>)]
        first_seed: u64,
        /// Noise levels β, in units of each observation's std under a random policy.
        #[arg(long, default_value = "0,0.25,0.5,1", value_delimiter = ',')]
        levels: Vec<f64>,
        /// Where to write every table (.json), rewritten after each one.
        #[arg(long, default_value = "rl_noise.json")]
        out: PathBuf,
    },
    /// The medians of one or more CSVs of `rfx rl compare` (or `attack`), together: the table
    /// `compare` prints, from files (a study stopped part-way, or run in pieces).
    Summarize {
        /// The CSV files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

/// The settings `rfx rl train` and `compare` share: the file, then the flags.
#[derive(clap::Args)]
pub struct RlSettings {
    /// Settings (TOML, any subset of the fields `--print-config` shows).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// cartpole (CartPole-v1, two actions), cartpole-continuous or pendulum [default: cartpole].
    #[arg(long)]
    pub env: Option<rfx::lab::rl::RlEnv>,
    /// ppo, a-ppo, a-ppo-bb, a-ppo-bb-sa, dqn or ddqn [default: ppo].
    #[arg(long)]
    pub algorithm: Option<rfx::lab::rl::Algorithm>,
    /// Training steps [default: 100000].
    #[arg(long, value_parser = unsigned::<u64>)]
    pub steps: Option<u64>,
    /// The seed [default: 0].
    #[arg(long, value_parser = unsigned::<u64>)]
    pub seed: Option<u64>,
    /// The radius A-PPO trains at, in units of each observation's std under a random
    /// policy [default: 0.3].
    #[arg(long)]
    pub epsilon: Option<f64>,
}

impl RlSettings {
    /// The defaults, then the file, then the flags, validated.
    pub fn resolve(&self) -> rfx::Result<rfx::lab::rl::RlConfig> {
        let mut layers = Vec::new();
        if let Some(path) = &self.config {
            layers.push(Layer::toml_file(path)?);
        }
        let mut flags = serde_json::Map::new();
        let mut set = |key: &str, v: Option<serde_json::Value>| {
            if let Some(v) = v {
                flags.insert(key.into(), v);
            }
        };
        set("env", self.env.map(|e| e.name().into()));
        set("algorithm", self.algorithm.map(|a| a.name().into()));
        set("steps", self.steps.map(Into::into));
        set("seed", self.seed.map(Into::into));
        set("epsilon", self.epsilon.map(Into::into));
        layers.push(Layer::new("flags", flags));
        rfx::lab::rl::configure(layers)
    }
}

/// The settings `explore` and `compare` share.
#[derive(clap::Args)]
pub struct Settings {
    /// The system: pendulum, cartpole or arm.
    #[arg(long, default_value = "pendulum")]
    pub env: EnvKind,
    /// The settings to start from: default (spends planning compute to save episodes) or
    /// fast (the earlier default, runs in seconds) [default: default].
    #[arg(long)]
    pub preset: Option<Preset>,
    /// gp, sparse-gp or ensemble [default: ensemble].
    #[arg(long)]
    pub model: Option<ModelKind>,
    /// Episodes, the first one random [default: 10].
    #[arg(long, value_parser = unsigned::<usize>)]
    pub episodes: Option<usize>,
    /// Steps per episode [default: 200].
    #[arg(long, value_parser = unsigned::<usize>)]
    pub steps: Option<usize>,
    /// The zero-shot task whose reward hucrl explores on (the pendulum's swing-up or
    /// keep-down, the cart-pole's balance or swing-up, the arm's reach or hold); compare gives
    /// it to hucrl only.
    #[arg(long, value_name = "TASK")]
    pub exploration_task: Option<String>,
    /// Solve the zero-shot tasks every N episodes (and after the last; 0: never)
    /// [default: 1 for explore, 5 for compare].
    #[arg(long, value_parser = unsigned::<usize>)]
    pub zero_shot_every: Option<usize>,
    /// A TOML file with explorer settings.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where to write the MCAP run log: a file for explore, a directory for compare
    /// [default: runs/ with a dated name per run].
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Write no run log.
    #[arg(long, conflicts_with = "log")]
    pub no_log: bool,
}

impl Settings {
    /// The preset, then the file, then the flags (with `strategy` and `seed` when given),
    /// validated; an exploration task the system does not have is refused here too, before
    /// any compute.
    pub fn resolve(
        &self,
        zero_shot_every: usize,
        strategy: Option<Strategy>,
        seed: Option<u64>,
    ) -> rfx::Result<CheckedExplorerConfig> {
        self.resolve_with(zero_shot_every, strategy, seed, None)
    }

    /// The settings of `compare`'s runs of `strategy`: [`Settings::resolve`], except that a
    /// reward-free strategy drops the exploration task (of the flag or the file), which is
    /// the task-planning strategies' alone, so that one comparison can hold both kinds.
    pub fn resolve_compare(
        &self,
        zero_shot_every: usize,
        strategy: Strategy,
    ) -> rfx::Result<CheckedExplorerConfig> {
        let drop_task = (!strategy.plans_task()).then(|| {
            let mut m = serde_json::Map::new();
            m.insert("exploration_task".into(), serde_json::Value::Null);
            Layer::new(format!("compare (strategy {strategy})"), m)
        });
        self.resolve_with(zero_shot_every, Some(strategy), None, drop_task)
    }

    fn resolve_with(
        &self,
        zero_shot_every: usize,
        strategy: Option<Strategy>,
        seed: Option<u64>,
        last: Option<Layer>,
    ) -> rfx::Result<CheckedExplorerConfig> {
        let mut command = serde_json::Map::new();
        command.insert("zero_shot_every".into(), zero_shot_every.into());
        let mut layers = vec![Layer::new("the command's defaults", command)];
        if let Some(path) = &self.config {
            layers.push(Layer::toml_file(path)?);
        }
        let mut flags = serde_json::Map::new();
        if let Some(v) = self.model {
            flags.insert("model".into(), serde_json::json!({ "kind": v }));
        }
        let mut set = |key: &str, v: Option<serde_json::Value>| {
            if let Some(v) = v {
                flags.insert(key.into(), v);
            }
        };
        set("preset", self.preset.map(|p| p.name().into()));
        set("episodes", self.episodes.map(Into::into));
        set("steps", self.steps.map(Into::into));
        set("zero_shot_every", self.zero_shot_every.map(Into::into));
        set(
            "exploration_task",
            self.exploration_task.clone().map(Into::into),
        );
        set("strategy", strategy.map(|s| s.name().into()));
        set("seed", seed.map(Into::into));
        layers.push(Layer::new("flags", flags));
        layers.extend(last);
        let c = explorer_settings(self.env, layers)?;
        let tasks = self.env.tasks();
        let names: Vec<&str> = tasks.iter().map(|t| t.name()).collect();
        c.exploration_task_index(&names)?;
        Ok(c)
    }

    /// Where the runs' logs go: `--log` names the file (explore, `file`) or the directory of
    /// dated names (compare), by default dated names in `runs/`.
    pub fn log_target(&self, file: bool) -> Option<LogTarget> {
        if self.no_log {
            return None;
        }
        Some(match &self.log {
            Some(path) if file => LogTarget::file(path),
            Some(dir) => LogTarget::dated(dir),
            None => LogTarget::dated("runs"),
        })
    }
}

/// An unsigned integer type a flag can hold, with its largest value.
trait Unsigned: TryFrom<u64> {
    const MAX: u64;
}

impl Unsigned for u64 {
    const MAX: u64 = u64::MAX;
}

impl Unsigned for usize {
    const MAX: u64 = usize::MAX as u64;
}

/// The value parser of every unsigned integer flag. clap's own calls `--seed -1` an
/// unexpected argument (hence `allow_negative_numbers` on the commands) or says "invalid
/// digit found in string"; this says what is valid.
fn unsigned<T: Unsigned>(text: &str) -> Result<T, String> {
    let range = || format!("expected an integer in 0..={}", T::MAX);
    let value: u64 = text.parse().map_err(|_| range())?;
    T::try_from(value).map_err(|_| range())
}

/// Seeds `first` … `first + count − 1`, refusing a range past the largest seed.
pub fn seed_range(first: u64, count: u64) -> rfx::Result<std::ops::Range<u64>> {
    match first.checked_add(count) {
        Some(end) if count > 0 => Ok(first..end),
        _ => Err(rfx::core::Error::invalid(
            "--seeds",
            count,
            format!(
                "at least 1, with --first-seed {first} + --seeds ≤ {}",
                u64::MAX
            ),
        )
        .into()),
    }
}
