//! Sizes this machine cannot hold end the command with a clear error naming the setting and
//! the memory, never with a signal. Nothing large is allocated: a
//! regression aborts (SIGABRT) or runs out of memory instead of failing here quickly.

use std::os::unix::process::ExitStatusExt;

use crate::common::{cli_dir, rfx};

/// Asserts a plain failure (the CLI's error exit code, no signal) whose stderr names `setting` and says how
/// much memory it would need; returns stderr.
fn refused(out: &std::process::Output, setting: &str) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.signal(), None, "killed by a signal: {stderr}");
    assert!(matches!(out.status.code(), Some(c) if c != 0), "{stderr}");
    assert!(stderr.contains(setting), "{stderr}");
    assert!(stderr.contains("of memory; this machine has"), "{stderr}");
    stderr
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_billion_episodes_exit_with_an_error_not_a_signal() {
    let dir = cli_dir("memory-episodes");
    let out = rfx(&[
        "explore",
        "--episodes",
        "1000000000",
        "--no-log",
        "--out",
        dir.join("m.json").to_str().unwrap(),
    ]);
    refused(
        &out,
        "episodes × steps = 1000000000 × 200 = 200000000000 transitions",
    );
    assert!(!dir.join("m.json").exists());
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_huge_planning_horizon_in_a_config_exits_with_an_error() {
    let dir = cli_dir("memory-horizon");
    let config = dir.join("horizon.toml");
    std::fs::write(&config, "[mpc.icem]\nhorizon = 100000000\n").unwrap();
    let log = dir.join("run.mcap");
    let out = rfx(&[
        "explore",
        "--config",
        config.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    refused(
        &out,
        "icem colored-noise tables (horizon/2 + 1) × horizon × 2",
    );
    // Refused with the settings, before the log is created.
    assert!(!log.exists());
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_huge_ensemble_in_a_config_exits_with_an_error() {
    let dir = cli_dir("memory-ensemble");
    let config = dir.join("ensemble.toml");
    std::fs::write(&config, "[model.ensemble]\nhidden = [1000000000000]\n").unwrap();
    let out = rfx(&["explore", "--config", config.to_str().unwrap(), "--no-log"]);
    refused(&out, "hidden = [1000000000000]");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_huge_robust_search_exits_with_an_error() {
    let dir = cli_dir("memory-robust");
    let config = dir.join("robust.toml");
    std::fs::write(&config, "[search]\npopulation = 1000000000000000\n").unwrap();
    let out = rfx(&["robust", "noise", "--config", config.to_str().unwrap()]);
    refused(
        &out,
        "search population × parameters × 2 = 1000000000000000 × 5 × 2",
    );
}
