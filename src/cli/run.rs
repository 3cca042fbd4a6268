//! The commands, each printing for a terminal what the application layer computes.

use std::io::Write;

use rfx_core::explore::ExplorerConfig;
use rfx_core::record::RunLog;
use rfx_lab::robust::{self, RobustConfig};
use rfx_lab::simulate::{StepRecord, rollout};
use rfx_lab::{report, session};

use super::{Cli, Command, Progress, seed_range};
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
            eprintln!(
                "exploring {env} with {} on a {} model, {} episodes of {} steps, seed {}",
                c.strategy, c.model.kind, c.episodes, c.steps, c.seed
            );
            let log = settings.log_path(&c, true);
            let progress = Progress::new(&c)?;
            let target = rfx::lab::Target::builtin(env, c.seed)?;
            let result = session::run_target(target, c, log.as_deref(), |event| {
                progress.show(event);
                Ok(())
            });
            progress.finish();
            let result = result?;
            print!("{}", report::table(&result));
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
                report::write(&path, &[result])?;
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
            let base = settings.resolve(5, None, None)?;
            let mut results = Vec::new();
            for strategy in &strategies {
                for seed in seed_range(first_seed, seeds)? {
                    let config = ExplorerConfig {
                        strategy: *strategy,
                        seed,
                        ..base.clone()
                    };
                    let log = settings.log_path(&config, false);
                    let r = session::run(env, config, log.as_deref(), |_| {})?;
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
                Some(path) => robust::load(path)?,
                None => RobustConfig::default(),
            };
            if print_config {
                print!("{}", robust::config_toml(&config)?);
                return Ok(());
            }
            let report = robust::run(
                experiment,
                &config,
                &methods,
                seed_range(first_seed, seeds)?,
                log.as_deref(),
                |line| eprintln!("{line}"),
                || Ok(()),
            )?;
            print!("{}", report.markdown());
            if let Some(path) = out {
                let csv = path.extension().is_some_and(|e| e == "csv");
                let text = if csv { report.csv()? } else { report.json()? };
                std::fs::write(&path, text).map_err(|e| rfx::Error::file(&path, e))?;
                eprintln!("results written to {}", path.display());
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
