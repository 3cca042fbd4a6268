//! The `rfx` command line tool.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use rfx::core::explore::ModelKind;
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
        /// The system: pendulum or cartpole.
        #[arg(long, default_value = "pendulum")]
        env: EnvKind,
        /// opax, orx, mean, pets or random [default: opax].
        #[arg(long)]
        strategy: Option<Strategy>,
        /// gp, sparse-gp or ensemble [default: ensemble].
        #[arg(long)]
        model: Option<ModelKind>,
        /// Episodes, the first one random [default: 10].
        #[arg(long)]
        episodes: Option<usize>,
        /// Steps per episode [default: 200].
        #[arg(long)]
        steps: Option<usize>,
        /// Seed of the run [default: 0].
        #[arg(long)]
        seed: Option<u64>,
        /// Solve the zero-shot tasks every N episodes (and after the last; 0: never) [default: 1].
        #[arg(long)]
        zero_shot_every: Option<usize>,
        /// A TOML file with explorer settings.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Print the effective settings as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// Write the per-episode metrics here (.json or .csv).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// Run several strategies over several seeds and write their metrics.
    Compare {
        /// The system: pendulum or cartpole.
        #[arg(long, default_value = "pendulum")]
        env: EnvKind,
        /// Comma-separated strategies.
        #[arg(
            long,
            default_value = "opax,orx,mean,pets,random",
            value_delimiter = ','
        )]
        strategies: Vec<Strategy>,
        /// gp, sparse-gp or ensemble.
        #[arg(long, default_value = "ensemble")]
        model: ModelKind,
        /// Episodes per run.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Steps per episode.
        #[arg(long, default_value_t = 200)]
        steps: usize,
        /// Seeds 0 … N−1.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// Solve the zero-shot tasks every N episodes (and after the last; 0: never).
        #[arg(long, default_value_t = 5)]
        zero_shot_every: usize,
        /// Where to write the metrics (.json or .csv).
        #[arg(long, default_value = "compare.csv")]
        out: std::path::PathBuf,
    },
}

fn run(cli: Cli) -> rfx::Result<()> {
    match cli.command {
        Command::Explore {
            env,
            strategy,
            model,
            episodes,
            steps,
            seed,
            zero_shot_every,
            config,
            print_config,
            out,
        } => {
            let mut c = rfx::explore::preset(env, Strategy::Opax, ModelKind::Ensemble, 10, 0);
            if let Some(path) = config {
                c = rfx::explore::load_config(&path, c)?;
            }
            if let Some(v) = strategy {
                c.strategy = v;
            }
            if let Some(v) = model {
                c.model.kind = v;
            }
            if let Some(v) = episodes {
                c.episodes = v;
            }
            if let Some(v) = steps {
                c.steps = v;
            }
            if let Some(v) = seed {
                c.seed = v;
            }
            if let Some(v) = zero_shot_every {
                c.zero_shot_every = v;
            }
            if print_config {
                print!("{}", rfx::explore::config_toml(&c)?);
                return Ok(());
            }
            eprintln!(
                "exploring {env} with {} on a {} model, {} episodes of {} steps, seed {}",
                c.strategy, c.model.kind, c.episodes, c.steps, c.seed
            );
            let result = rfx::explore::run_with_progress(env, c)?;
            print!("{}", rfx::explore::table(&result));
            println!("explore: {:.1} s", result.seconds);
            if let Some(path) = out {
                rfx::explore::write(&path, &[result])?;
                eprintln!("metrics written to {}", path.display());
            }
            Ok(())
        }
        Command::Compare {
            env,
            strategies,
            model,
            episodes,
            steps,
            seeds,
            zero_shot_every,
            out,
        } => {
            let mut results = Vec::new();
            for strategy in &strategies {
                for seed in 0..seeds {
                    let mut config = rfx::explore::preset(env, *strategy, model, episodes, seed);
                    config.steps = steps;
                    config.zero_shot_every = zero_shot_every;
                    let r = rfx::explore::run(env, config, |_| {})?;
                    let last = r.episodes.last();
                    eprintln!(
                        "{strategy} seed {seed}: {} ({:.1} s)",
                        last.map(rfx::explore::episode_line).unwrap_or_default(),
                        r.seconds
                    );
                    results.push(r);
                }
            }
            rfx::explore::write(&out, &results)?;
            println!(
                "compare: {} runs written to {}",
                results.len(),
                out.display()
            );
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
