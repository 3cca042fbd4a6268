//! The `rfx` command line tool.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use rfx::core::explore::{ExplorerConfig, ModelKind};
use rfx::core::plan::Strategy;
use rfx::sim::EnvKind;
use rfx::simulate::{Policy, StepRecord, rollout};

/// rfx: reward-free exploration of dynamical systems.
///
/// rfx chooses where to collect data on a system with unknown dynamics so that the learned
/// model is accurate everywhere the system can reach; any task is then solved zero-shot.
#[derive(Parser)]
#[command(name = "rfx", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Roll a built-in system out under a fixed policy and print a summary.
    Simulate {
        /// The system: pendulum or cartpole.
        #[arg(long, default_value = "pendulum")]
        env: EnvKind,
        /// The policy: random (uniform actions) or zero.
        #[arg(long, default_value = "random")]
        policy: Policy,
        /// Number of steps in total.
        #[arg(long, default_value_t = 1000)]
        steps: usize,
        /// Steps per episode (a new episode also starts after a termination).
        #[arg(long, default_value_t = 200)]
        episode_length: usize,
        /// Seed of every random draw (start states, noise, the random policy).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print every N-th step as a table row (0: summary only).
        #[arg(long, default_value_t = 0)]
        print_every: usize,
    },
    /// Explore a built-in system with one strategy and report the per-episode metrics.
    ///
    /// Settings come from the built-in preset, then from `--config FILE.toml` (any subset of
    /// the fields `--print-config` shows), then from the flags given.
    Explore {
        #[command(flatten)]
        settings: Settings,
        /// opax, orx, mean, pets, random or hucrl [default: opax].
        #[arg(long)]
        strategy: Option<Strategy>,
        /// Seed of the run [default: 0].
        #[arg(long)]
        seed: Option<u64>,
        /// Print the effective settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// Write the per-episode metrics here (.json or .csv).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// Run several strategies over several seeds, write their metrics and print a summary.
    ///
    /// Every run uses the same settings (preset, then `--config`, then flags) except its
    /// strategy and seed. The metrics file is rewritten after every run, so an interrupted
    /// comparison keeps the runs it finished.
    Compare {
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
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// The first seed, to extend an earlier study with new seeds.
        #[arg(long, default_value_t = 0)]
        first_seed: u64,
        /// Where to write the metrics (.json or .csv).
        #[arg(long, default_value = "compare.csv")]
        out: std::path::PathBuf,
    },
    /// Robustness of policies found by derivative-free search on the balance cart-pole:
    /// `noise` (the observation-noise table φ), `sweep` (return as the pole's length or mass
    /// is scaled), `adversary` (average against worst-case return), `model` (RH-UCRL and its
    /// baselines searched on a learned model of the disturbed cart-pole, judged on the true one).
    Robust {
        /// The experiment: noise, sweep, adversary or model.
        experiment: rfx::robust::Experiment,
        /// Settings (TOML, any subset of the fields `--print-config` shows).
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Comma-separated search methods: ars, cem, ga (for `model`, the agent's).
        #[arg(long, default_value = "ars,cem,ga", value_delimiter = ',')]
        methods: Vec<rfx::core::robust::SearchMethod>,
        /// How many seeds: `--first-seed` … `--first-seed` + N − 1.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// The first seed, to extend an earlier study with new seeds.
        #[arg(long, default_value_t = 0)]
        first_seed: u64,
        /// Where to write every result: JSON, or CSV (one row per value) for a `.csv` path.
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Print the settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// `model` only: write each seed's exploration and its results to the MCAP run log
        /// `DIR/model_seed{N}.mcap` (read with `rfx inspect`).
        #[arg(long, value_name = "DIR")]
        log: Option<std::path::PathBuf>,
    },
    /// Print a run log's outcome, settings, per-episode metrics, results and channel statistics.
    Inspect {
        /// The MCAP file (or, with --recover, a crashed run's NAME or NAME.part).
        path: std::path::PathBuf,
        /// Read every complete chunk of an unfinished or damaged file.
        #[arg(long)]
        recover: bool,
    },
}

/// The settings `explore` and `compare` share.
#[derive(clap::Args)]
struct Settings {
    /// The system: pendulum or cartpole.
    #[arg(long, default_value = "pendulum")]
    env: EnvKind,
    /// gp, sparse-gp or ensemble [default: ensemble].
    #[arg(long)]
    model: Option<ModelKind>,
    /// Episodes, the first one random [default: 10].
    #[arg(long)]
    episodes: Option<usize>,
    /// Steps per episode [default: 200].
    #[arg(long)]
    steps: Option<usize>,
    /// Solve the zero-shot tasks every N episodes (and after the last; 0: never)
    /// [default: 1 for explore, 5 for compare].
    #[arg(long)]
    zero_shot_every: Option<usize>,
    /// A TOML file with explorer settings.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Where to write the MCAP run log: a file for explore, a directory for compare
    /// [default: runs/ with a dated name per run].
    #[arg(long)]
    log: Option<std::path::PathBuf>,
    /// Write no run log.
    #[arg(long, conflicts_with = "log")]
    no_log: bool,
}

impl Settings {
    /// Preset, then the file, then the flags.
    fn resolve(&self, zero_shot_every: usize) -> rfx::Result<ExplorerConfig> {
        let mut c = rfx::explore::preset(self.env, Strategy::Opax, ModelKind::Ensemble, 10, 0);
        c.zero_shot_every = zero_shot_every;
        if let Some(path) = &self.config {
            c = rfx::explore::load_config(path, c)?;
        }
        if let Some(v) = self.model {
            c.model.kind = v;
        }
        if let Some(v) = self.episodes {
            c.episodes = v;
        }
        if let Some(v) = self.steps {
            c.steps = v;
        }
        if let Some(v) = self.zero_shot_every {
            c.zero_shot_every = v;
        }
        c.validate()?;
        Ok(c)
    }

    /// The log file of a run with `config`: `file` names it (explore), otherwise a dated name
    /// in `--log` (compare) or `runs/`.
    fn log_path(&self, config: &ExplorerConfig, file: bool) -> Option<std::path::PathBuf> {
        if self.no_log {
            return None;
        }
        match &self.log {
            Some(path) if file => Some(path.clone()),
            Some(dir) => Some(rfx::explore::default_log_path(dir, config, self.env)),
            None => Some(rfx::explore::default_log_path(
                std::path::Path::new("runs"),
                config,
                self.env,
            )),
        }
    }
}

/// Seeds `first` … `first + count − 1`, refusing a range past the largest seed.
fn seed_range(first: u64, count: u64) -> rfx::Result<std::ops::Range<u64>> {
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

fn run(cli: Cli) -> rfx::Result<()> {
    match cli.command {
        Command::Explore {
            settings,
            strategy,
            seed,
            print_config,
            out,
        } => {
            let env = settings.env;
            let mut c = settings.resolve(1)?;
            if let Some(v) = strategy {
                c.strategy = v;
            }
            if let Some(v) = seed {
                c.seed = v;
            }
            c.validate()?;
            if print_config {
                print!("{}", rfx::explore::config_toml(&c)?);
                return Ok(());
            }
            eprintln!(
                "exploring {env} with {} on a {} model, {} episodes of {} steps, seed {}",
                c.strategy, c.model.kind, c.episodes, c.steps, c.seed
            );
            let log = settings.log_path(&c, true);
            let result = rfx::explore::run_with_progress(env, c, log.as_deref())?;
            print!("{}", rfx::explore::table(&result));
            println!("explore: {:.1} s", result.seconds);
            if let Some(path) = &result.log {
                let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
                println!(
                    "log: {} ({:.1} kB, {:.3} s writing it, {:.2} % of the run)",
                    path.display(),
                    bytes as f64 / 1e3,
                    result.log_seconds,
                    100.0 * result.log_seconds / result.seconds
                );
            }
            if let Some(path) = out {
                rfx::explore::write(&path, &[result])?;
                eprintln!("metrics written to {}", path.display());
            }
            Ok(())
        }
        Command::Compare {
            settings,
            strategies,
            seeds,
            first_seed,
            out,
        } => {
            let env = settings.env;
            let base = settings.resolve(5)?;
            let mut results = Vec::new();
            for strategy in &strategies {
                for seed in seed_range(first_seed, seeds)? {
                    let config = ExplorerConfig {
                        strategy: *strategy,
                        seed,
                        ..base.clone()
                    };
                    let log = settings.log_path(&config, false);
                    let r = rfx::explore::run(env, config, log.as_deref(), |_| {})?;
                    let last = r.episodes.last();
                    eprintln!(
                        "{strategy} seed {seed}: {} ({:.1} s)",
                        last.map(rfx::explore::episode_line).unwrap_or_default(),
                        r.seconds
                    );
                    results.push(r);
                    rfx::explore::write(&out, &results)?;
                }
            }
            print!("{}", rfx::explore::summary(&results));
            println!(
                "compare: {} runs written to {}",
                results.len(),
                out.display()
            );
            Ok(())
        }
        Command::Robust {
            experiment,
            config,
            methods,
            seeds,
            first_seed,
            out,
            print_config,
            log,
        } => {
            let config = match &config {
                Some(path) => rfx::robust::load(path)?,
                None => rfx::robust::RobustConfig::default(),
            };
            if print_config {
                print!("{}", rfx::robust::config_toml(&config)?);
                return Ok(());
            }
            let report = rfx::robust::run(
                experiment,
                &config,
                &methods,
                seed_range(first_seed, seeds)?,
                log.as_deref(),
                |line| eprintln!("{line}"),
                || Ok(()),
            )?;
            print!("{}", report.markdown);
            if let Some(path) = out {
                let csv = path.extension().is_some_and(|e| e == "csv");
                std::fs::write(&path, if csv { &report.csv } else { &report.json })?;
                eprintln!("results written to {}", path.display());
            }
            Ok(())
        }
        Command::Inspect { path, recover } => {
            let log = if recover {
                rfx::core::record::RunLog::recover(&path)?
            } else {
                rfx::core::record::RunLog::open(&path)?
            };
            print!("{}", rfx::explore::inspect(&log)?);
            Ok(())
        }
        Command::Simulate {
            env,
            policy,
            steps,
            episode_length,
            seed,
            print_every,
        } => {
            let mut system = env.make()?;
            let tasks = env.tasks();
            let stdout = std::io::stdout();
            let mut out = stdout.lock();
            if print_every > 0 {
                let names: Vec<&str> = tasks.iter().map(|t| t.name()).collect();
                writeln!(
                    out,
                    "step\tepisode\tobservation\taction\t{}",
                    names.join("\t")
                )?;
            }
            let mut write_error = None;
            let summary = rollout(
                system.as_mut(),
                &tasks,
                policy,
                steps,
                episode_length,
                seed,
                |r: &StepRecord<'_>| {
                    if print_every > 0
                        && r.step.is_multiple_of(print_every)
                        && write_error.is_none()
                    {
                        let join = |v: &[f64]| {
                            v.iter()
                                .map(|x| format!("{x:+.4}"))
                                .collect::<Vec<_>>()
                                .join(" ")
                        };
                        let rewards: Vec<String> =
                            r.rewards.iter().map(|x| format!("{x:.4}")).collect();
                        if let Err(e) = writeln!(
                            out,
                            "{}\t{}\t{}\t{}\t{}",
                            r.step,
                            r.episode,
                            join(r.observation),
                            join(r.action),
                            rewards.join("\t")
                        ) {
                            write_error = Some(e);
                        }
                    }
                },
            )?;
            if let Some(e) = write_error {
                return Err(e.into());
            }
            writeln!(out, "{summary}")?;
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
