//! The commands, each printing for a terminal what the application layer computes.

use std::io::Write;

use rfx_core::explore::ExplorerConfig;
use rfx_core::record::RunLog;
use rfx_lab::output::{Format, OutputFile};
use rfx_lab::robust::{self, RobustConfig};
use rfx_lab::simulate::{StepRecord, rollout};
use rfx_lab::{report, session};

use super::{Cli, Command, Interrupt, Progress, seed_range};
use crate as rfx;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> rfx::Result<()> {
    match cli.command {
        Command::Explore {
            settings,
            strategy,
            seed,
            print_config,
            out,
        } => {
            let env = settings.env;
            let c = settings.resolve(1, strategy, seed)?;
            if print_config {
                print!("{}", rfx::lab::settings::to_toml(&c)?);
                return Ok(());
            }
            // Every output is checked before the first step.
            let out = out.map(|p| OutputFile::new("--out", &p)).transpose()?;
            let interrupt = Interrupt::install()?;
            eprintln!(
                "exploring {env} with {} on the {} model, {} episodes of {} steps, seed {}",
                c.strategy, c.model.kind, c.episodes, c.steps, c.seed
            );
            let log = settings.log_target(true);
            let progress = Progress::new(&c)?;
            let target = rfx::lab::Target::builtin(env, c.seed)?;
            let outcome = session::run_target(target, c, log.as_ref(), |event| {
                progress.show(event);
                interrupt.check()
            });
            progress.finish();
            // What the run finished is shown and written even when it (or its log) failed,
            // each output independently of the others.
            let (result, error) = match outcome {
                Ok(r) => (r, None),
                Err(rfx::Error::Stopped {
                    error,
                    log_error,
                    result,
                }) => {
                    let error = match log_error {
                        Some(l) => {
                            eprintln!("error: the run log could not be finished: {l}");
                            *error
                        }
                        None => *error,
                    };
                    (*result, Some(error))
                }
                Err(e) => return Err(e),
            };
            if !result.episodes.is_empty() {
                print!("{}", report::table(&result));
            }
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
            if let Some(out) = &out {
                match report::write(out, std::slice::from_ref(&result)) {
                    Ok(()) => eprintln!(
                        "metrics of {} episodes written to {}",
                        result.episodes.len(),
                        out.path().display()
                    ),
                    Err(e) if error.is_some() => eprintln!("error: {e}"),
                    Err(e) => return Err(e),
                }
            }
            match error {
                Some(e) => Err(e),
                None => Ok(()),
            }
        }
        Command::Compare {
            settings,
            strategies,
            seeds,
            first_seed,
            out,
        } => {
            let env = settings.env;
            // Every strategy's settings are checked before the first run.
            let configs = strategies
                .iter()
                .map(|s| settings.resolve_compare(5, *s))
                .collect::<rfx::Result<Vec<_>>>()?;
            let seeds = seed_range(first_seed, seeds)?;
            let out = OutputFile::new("--out", &out)?;
            let interrupt = Interrupt::install()?;
            let log = settings.log_target(false);
            let mut results = Vec::new();
            for (strategy, base) in strategies.iter().zip(&configs) {
                for seed in seeds.clone() {
                    let config = ExplorerConfig {
                        seed,
                        ..base.clone()
                    };
                    // A stopped run keeps its finished episodes in its log; the table keeps
                    // the runs that finished.
                    let progress = Progress::labelled(&config, &format!("{strategy} seed {seed}"))?;
                    let outcome = session::run_target(
                        rfx::lab::Target::builtin(env, seed)?,
                        config,
                        log.as_ref(),
                        |event| {
                            progress.show(event);
                            interrupt.check()
                        },
                    );
                    progress.finish();
                    let r = outcome?;
                    let last = r.episodes.last();
                    eprintln!(
                        "{strategy} seed {seed}: {} ({:.1} s)",
                        last.map(report::episode_line).unwrap_or_default(),
                        r.seconds
                    );
                    results.push(r);
                    report::write(&out, &results)?;
                }
            }
            print!("{}", report::summary(&results));
            println!(
                "compare: {} runs written to {}",
                results.len(),
                out.path().display()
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
                Some(path) => robust::load(path)?,
                None => RobustConfig::default(),
            };
            if print_config {
                print!("{}", robust::config_toml(&config)?);
                return Ok(());
            }
            let out = out.map(|p| OutputFile::new("--out", &p)).transpose()?;
            let interrupt = Interrupt::install()?;
            let report = robust::run(
                experiment,
                &config,
                &methods,
                seed_range(first_seed, seeds)?,
                log.as_deref(),
                |line| eprintln!("{line}"),
                || interrupt.check(),
            )?;
            print!("{}", report.markdown());
            if let Some(out) = out {
                let text = match out.format() {
                    Format::Csv => report.csv()?,
                    Format::Json => report.json()?,
                };
                out.write(&text)?;
                eprintln!("results written to {}", out.path().display());
            }
            Ok(())
        }
        Command::Inspect { path, recover } => {
            let log = if recover {
                RunLog::recover(&path)?
            } else {
                RunLog::open(&path)?
            };
            print!("{}", rfx::lab::inspect::inspect(&log)?);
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
                )
                .map_err(|e| rfx::Error::file("standard output", e))?;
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
                return Err(rfx::Error::file("standard output", e));
            }
            writeln!(out, "{summary}").map_err(|e| rfx::Error::file("standard output", e))?;
            Ok(())
        }
    }
}
