//! The `rfx` binary: `simulate`, its errors, and `--help`.

use crate::common::rfx;

#[test]
fn simulate_prints_a_table_and_a_summary() {
    let out = rfx(&[
        "simulate",
        "--env",
        "cartpole",
        "--policy",
        "zero",
        "--steps",
        "30",
        "--print-every",
        "10",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.starts_with("step\tepisode\tobservation\taction\tbalance\tswing-up"),
        "{text}"
    );
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with(|c: char| c.is_ascii_digit()))
            .count(),
        3
    );
    assert!(text.contains("system        cartpole"), "{text}");
    assert!(text.contains("steps         30 in 1 episodes"), "{text}");
}

#[test]
fn simulate_is_reproducible() {
    let args = [
        "simulate",
        "--env",
        "pendulum",
        "--steps",
        "50",
        "--seed",
        "9",
        "--print-every",
        "1",
    ];
    let table = |out: std::process::Output| -> Vec<String> {
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter(|l| !l.starts_with("speed"))
            .map(String::from)
            .collect()
    };
    assert_eq!(table(rfx(&args)), table(rfx(&args)));
}

#[test]
fn unknown_names_are_rejected_with_the_choices() {
    let out = rfx(&["simulate", "--env", "acrobot"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown environment 'acrobot'; valid choices: pendulum, cartpole, arm"),
        "{err}"
    );
    let out = rfx(&["simulate", "--policy", "smart"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("valid choices: random, zero"), "{err}");
    let out = rfx(&["simulate", "--episode-length", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("episode_length"));
}

#[test]
fn help_describes_the_tool() {
    let out = rfx(&["--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("reward-free exploration"), "{text}");
    assert!(text.contains("simulate"), "{text}");
}
