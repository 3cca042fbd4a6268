//! The `rfx` command line tool.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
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
}

fn run(cli: Cli) -> rfx::Result<()> {
    match cli.command {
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
