//! What the CLI says about bad input: every message names
//! the flag or setting, the value and what is valid.

use clap::CommandFactory;

use crate::common::{cli_dir, rfx};

/// The `rfx` run's stderr, after checking that it failed.
fn fails(args: &[&str]) -> String {
    let out = rfx(args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{args:?} succeeded: {stderr}");
    stderr
}

#[test]
fn a_negative_seed_is_an_invalid_value_with_the_range() {
    // It was "unexpected argument '-1' found".
    let e = fails(&["explore", "--seed", "-1"]);
    assert!(e.contains("invalid value '-1' for '--seed <SEED>'"), "{e}");
    assert!(e.contains("an integer in 0..=18446744073709551615"), "{e}");
    let e = fails(&["explore", "--seed", "18446744073709551616"]);
    assert!(e.contains("0..=18446744073709551615"), "{e}");
}

#[test]
fn every_numeric_flag_says_its_value_and_range() {
    // Every flag taking a value: the numeric ones (a number parses, a word does not) refuse
    // `-1` and `2.5` naming the value and the range; no flag calls `-1` an unknown argument.
    let cli = rfx::cli::Cli::command();
    let mut numeric = Vec::new();
    for sub in cli.get_subcommands() {
        let name = sub.get_name();
        for arg in sub.get_arguments() {
            let (Some(long), true) = (arg.get_long(), arg.get_action().takes_values()) else {
                continue;
            };
            let flag = format!("--{long}");
            let parse =
                |v: &str| rfx::cli::Cli::command().try_get_matches_from(["rfx", name, &flag, v]);
            if let Err(e) = parse("-1")
                && e.kind() == clap::error::ErrorKind::UnknownArgument
            {
                panic!("{name} {flag} -1: {e}");
            }
            if parse("5").is_err() || parse("five").is_ok() {
                continue;
            }
            numeric.push(format!("{name} {flag}"));
            for bad in ["-1", "2.5", "five"] {
                let e = parse(bad).unwrap_err().to_string();
                assert!(
                    e.contains(&format!("invalid value '{bad}' for '{flag}")),
                    "{e}"
                );
                assert!(e.contains("expected an integer in 0..="), "{e}");
            }
        }
    }
    for expected in [
        "simulate --steps",
        "explore --seed",
        "explore --episodes",
        "compare --seeds",
    ] {
        assert!(
            numeric.iter().any(|n| n == expected),
            "{expected} not among {numeric:?}"
        );
    }
    assert!(numeric.len() >= 12, "{numeric:?}");
}

#[test]
fn a_missing_config_file_is_named_as_such() {
    for args in [
        &["explore", "--config", "no-such-file.toml"][..],
        &["compare", "--config", "no-such-file.toml"],
        &["robust", "noise", "--config", "no-such-file.toml"],
    ] {
        let e = fails(args);
        assert!(
            e.contains("config file no-such-file.toml:"),
            "{args:?}: {e}"
        );
    }
}

/// `rfx explore --config FILE --print-config`'s error for a file holding `text`.
fn config_error(name: &str, text: &str) -> String {
    let dir = cli_dir("messages");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    fails(&[
        "explore",
        "--config",
        path.to_str().unwrap(),
        "--print-config",
    ])
}

#[test]
fn bad_settings_name_the_setting_the_value_and_the_range() {
    let cases = [
        // It printed "expected see IcemConfig's docs for the range".
        (
            "keep",
            "[mpc.icem]\nkeep_elites = 2\n",
            "mpc.icem.keep_elites = 2: expected a fraction in [0, 1]",
        ),
        // It blamed `weight_decay`, which was left at its default.
        (
            "lr",
            "[model.ensemble]\nlearning_rate = 20000\n",
            "learning_rate · weight_decay = 20000 · 0.0001 = 2",
        ),
        // It failed after the first episode with "training inputs: no data".
        (
            "holdout",
            "holdout_every = 1\n",
            "holdout_every = 1: expected 0",
        ),
        (
            "zero_shot",
            "[zero_shot_mpc.icem]\nelites = 0\n",
            "zero_shot_mpc.icem.elites = 0",
        ),
        // serde said "expected usize".
        (
            "ten",
            "episodes = \"ten\"\n",
            "`episodes` = \"ten\": expected an integer in 0..=18446744073709551615",
        ),
        (
            "negative",
            "episodes = -3\n",
            "`episodes` = -3: expected an integer in 0..=",
        ),
        (
            "fraction",
            "episodes = 2.5\n",
            "`episodes` = 2.5: expected an integer in 0..=",
        ),
        // It said `invalid type: null` (TOML's nan became JSON's null).
        (
            "nan",
            "[mpc.icem]\ninitial_std = nan\n",
            "`mpc.icem.initial_std` = NaN: expected a finite number",
        ),
        (
            "table",
            "mpc = 3\n",
            "`mpc` = 3: expected a table of settings",
        ),
        (
            "nested",
            "[mpc.icem.extra]\nx = 1\n",
            "unknown setting mpc.icem.extra; valid beside mpc.icem.extra: elites",
        ),
    ];
    for (name, text, expected) in cases {
        let e = config_error(name, text);
        assert!(e.contains(expected), "{name}: {e}");
        assert!(!e.contains("usize") && !e.contains("docs"), "{name}: {e}");
        if e.contains("config:") {
            assert!(
                e.contains(&format!("{name}.toml")),
                "{name}: the file is not named: {e}"
            );
        }
    }
}

#[test]
fn compare_refuses_pets_with_a_gp_before_any_run() {
    // It failed when PETS's first run planned, after the runs before it had been spent.
    let dir = cli_dir("compare_pets_gp");
    let out = dir.join("c.csv");
    let e = fails(&[
        "compare",
        "--env",
        "pendulum",
        "--strategies",
        "random,pets",
        "--model",
        "gp",
        "--seeds",
        "1",
        "--out",
        out.to_str().unwrap_or_default(),
    ]);
    assert!(
        e.contains("strategy = pets") && e.contains("'gp' has 1"),
        "{e}"
    );
    // No run started: none printed its summary line.
    assert!(!e.contains("random seed 0"), "{e}");
}
