//! The commands, each printing for a terminal what the application layer computes.

use std::io::Write;

use rfx_core::explore::ExplorerConfig;
use rfx_core::record::RunLog;
use rfx_lab::output::{Format, OutputFile};
use rfx_lab::robust::{self, RobustConfig};
use rfx_lab::simulate::{StepRecord, rollout};
use rfx_lab::{report, session};

use super::{Cli, Command, Interrupt, Progress, RlCommand, RlProgress, seed_range};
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
            let testbed = rfx::lab::Testbed::builtin(env, c.seed)?;
            let outcome = session::run_testbed(testbed, c, log.as_ref(), |event| {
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
            if let Some(line) = report::timing_line(&result.episodes) {
                println!("{line} (rfx inspect --timing LOG: per episode)");
            }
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
                        ..ExplorerConfig::clone(base)
                    };
                    // A stopped run keeps its finished episodes in its log; the table keeps
                    // the runs that finished.
                    let progress = Progress::labelled(&config, &format!("{strategy} seed {seed}"))?;
                    let outcome = session::run_testbed(
                        rfx::lab::Testbed::builtin(env, seed)?,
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
                None => RobustConfig::default().check()?,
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
        Command::Rl { command } => run_rl(command),
        Command::Inspect {
            path,
            recover,
            timing,
        } => {
            let log = if recover {
                RunLog::recover(&path)?
            } else {
                RunLog::open(&path)?
            };
            if timing {
                println!("run {}: seconds per episode", log.path.display());
                print!("{}", report::timing_table(&log.episodes));
            } else {
                print!("{}", rfx::lab::inspect::inspect(&log)?);
            }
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

fn run_rl(command: RlCommand) -> rfx::Result<()> {
    use rfx::lab::rl;
    match command {
        RlCommand::Train {
            settings,
            out,
            attack_epsilons,
            log,
            no_log,
            print_config,
        } => {
            let config = settings.resolve()?;
            if print_config {
                print!("{}", rl::config_toml(&config)?);
                return Ok(());
            }
            // The agent file is checked before the first step.
            OutputFile::new("--out", &out)?;
            let interrupt = Interrupt::install()?;
            let target = match (&log, no_log) {
                (_, true) => None,
                (Some(path), false) => Some(session::LogTarget::file(path)),
                (None, false) => Some(session::LogTarget::dated("runs")),
            };
            eprintln!(
                "training {} on {} for {} steps, seed {}",
                config.algorithm, config.env, config.steps, config.seed
            );
            let mut progress = RlProgress::new(config.steps, "");
            let outcome = rl::train_attacked(
                &config,
                target.as_ref(),
                &attack_epsilons,
                |it| {
                    progress.show(it);
                    interrupt.check()
                },
                |row| {
                    eprintln!(
                        "ε {:<5} {:<10} mean {:>8.1} ± {:.1}",
                        row.epsilon, row.attack, row.mean, row.std
                    );
                    interrupt.check()
                },
            );
            progress.finish();
            let (trained, _) = outcome?;
            trained.file.save(&out)?;
            println!(
                "trained {} in {:.1} s: unattacked return {:.1} ± {:.1} over {} episodes",
                config.algorithm,
                trained.seconds,
                trained.nominal.mean,
                trained.nominal.std,
                trained.nominal.returns.len()
            );
            println!("agent written to {}", out.display());
            if let Some(path) = &trained.log {
                println!("run log written to {}", path.display());
            }
            Ok(())
        }
        RlCommand::Attack {
            agent,
            epsilons,
            attacks,
            episodes,
            adversary_steps,
            p_attack,
            seed,
            out,
            log,
        } => {
            let file = rl::AgentFile::load(&agent)?;
            let mut eval = file.config.evaluation.clone();
            if !attacks.is_empty() {
                eval.attacks = attacks;
            }
            if let Some(n) = episodes {
                eval.episodes = n;
            }
            if let Some(n) = adversary_steps {
                eval.adversary_steps = n;
            }
            if let Some(p) = p_attack {
                eval.p_attack = p;
            }
            let epsilons = if epsilons.is_empty() {
                eval.epsilons.clone()
            } else {
                epsilons
            };
            let out = out.map(|p| OutputFile::new("--out", &p)).transpose()?;
            let interrupt = Interrupt::install()?;
            let mut recorder = match &log {
                Some(path) => Some(rfx::core::record::Recorder::create_with(
                    path,
                    rl::log_header(&file.config)?,
                )?),
                None => None,
            };
            let outcome = rl::attack(&file, &eval, &epsilons, seed, recorder.as_mut(), |row| {
                eprintln!(
                    "ε {:<5} {:<10} mean {:>8.1} ± {:.1}",
                    row.epsilon, row.attack, row.mean, row.std
                );
                interrupt.check()
            });
            if let Some(r) = recorder {
                let path = r.finish_message(outcome.as_ref().err().map(|e| e.to_string()))?;
                eprintln!("run log written to {}", path.display());
            }
            let rows = outcome?;
            print!("{}", rl::attack_table(&rows));
            if let Some(out) = out {
                let text = match out.format() {
                    Format::Csv => rl::rows_csv(&rows),
                    Format::Json => serde_json::to_string_pretty(&rows)
                        .map_err(|e| rfx::Error::Config(e.to_string()))?,
                };
                out.write(&text)?;
                eprintln!("results written to {}", out.path().display());
            }
            Ok(())
        }
        RlCommand::Noise {
            settings,
            algorithms,
            seeds,
            first_seed,
            levels,
            out,
        } => {
            let config = settings.resolve()?;
            rl::check_levels(&levels)?;
            let seeds = seed_range(first_seed, seeds)?;
            let out = OutputFile::new("--out", &out)?;
            if out.format() != Format::Json {
                return Err(rfx::Error::Config(format!(
                    "--out {}: expected a .json file (the tables are nested)",
                    out.path().display()
                )));
            }
            // Every run's settings are checked before the first trains.
            let mut runs = Vec::new();
            for &algorithm in &algorithms {
                for seed in seeds.clone() {
                    let at = rl::RlConfig {
                        algorithm,
                        seed,
                        ..config.clone()
                    };
                    at.validate()?;
                    runs.push(at);
                }
            }
            let interrupt = Interrupt::install()?;
            let mut tables = Vec::new();
            for at in &runs {
                let table = rl::noise_table(at, &levels, &|| interrupt.check())?;
                eprintln!(
                    "{} seed {}: φ table of {} levels ({:.0} s)",
                    at.algorithm,
                    at.seed,
                    levels.len(),
                    table.seconds
                );
                tables.push(table);
                // Rewritten after every table: a study stopped part-way keeps them.
                out.write(
                    &serde_json::to_string_pretty(&tables)
                        .map_err(|e| rfx::Error::Config(e.to_string()))?,
                )?;
            }
            print!("{}", rl::noise_markdown(&tables));
            eprintln!("results written to {}", out.path().display());
            Ok(())
        }
        RlCommand::Summarize { files } => {
            let mut rows = Vec::new();
            for path in &files {
                let text = std::fs::read_to_string(path).map_err(|e| rfx::Error::file(path, e))?;
                rows.extend(rl::read_rows_csv(&text, &path.display().to_string())?);
            }
            print!("{}", rl::summary_table(&rows));
            Ok(())
        }
        RlCommand::Compare {
            settings,
            algorithms,
            seeds,
            first_seed,
            p_attack,
            out,
            log,
        } => {
            let config = settings.resolve()?;
            let out = OutputFile::new("--out", &out)?;
            let interrupt = Interrupt::install()?;
            let report = rl::compare(
                &config,
                &algorithms,
                seed_range(first_seed, seeds)?,
                &p_attack,
                log.as_deref(),
                |line, rows| {
                    eprintln!("{line}");
                    // Rewritten after every agent: a study stopped part-way keeps its rows.
                    if out.format() == Format::Csv {
                        out.write(&rl::rows_csv(rows))?;
                    }
                    Ok(interrupt.check()?)
                },
                || interrupt.check(),
            )?;
            print!("{}", report.table());
            let text = match out.format() {
                Format::Csv => report.csv(),
                Format::Json => serde_json::to_string_pretty(&report)
                    .map_err(|e| rfx::Error::Config(e.to_string()))?,
            };
            out.write(&text)?;
            eprintln!("results written to {}", out.path().display());
            Ok(())
        }
    }
}
