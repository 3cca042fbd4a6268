//! `rfx rl train | attack | compare` end to end on the smoke settings.

use crate::common::{cli_dir, rfx};

fn root_config(name: &str) -> String {
    format!("{}/examples/configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn train_saves_an_agent_that_attack_reads_and_the_log_inspects() {
    let dir = cli_dir("rl-train");
    let agent = dir.join("agent.json");
    let log = dir.join("train.mcap");
    std::fs::remove_file(&agent).ok();
    std::fs::remove_file(&log).ok();
    let config = root_config("rl_smoke.toml");
    let out = rfx(&[
        "rl",
        "train",
        "--config",
        &config,
        "--out",
        agent.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("unattacked return"), "{stdout}");
    assert!(agent.exists() && log.exists());
    let rows = dir.join("rows.csv");
    let out = rfx(&[
        "rl",
        "attack",
        agent.to_str().unwrap(),
        "--attacks",
        "random,divergence",
        "--epsilons",
        "0.2",
        "--out",
        rows.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("divergence") && table.contains("none"),
        "{table}"
    );
    let csv = std::fs::read_to_string(&rows).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3, "{csv}");
    let out = rfx(&["inspect", log.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("[iterations]"),
        "{text}"
    );
}

#[test]
fn bad_rl_input_is_refused_before_training_with_the_setting_named() {
    let dir = cli_dir("rl-bad");
    let agent = dir.join("agent.json");
    let out = rfx(&[
        "rl",
        "train",
        "--epsilon",
        "-1",
        "--out",
        agent.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("epsilon"), "{err}");
    let out = rfx(&[
        "rl",
        "train",
        "--algorithm",
        "ddqn",
        "--env",
        "pendulum",
        "--no-log",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("discrete"), "{err}");
    let out = rfx(&[
        "rl",
        "train",
        "--out",
        dir.join("agent.txt").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains(".json"), "{err}");
    let out = rfx(&["rl", "attack", dir.join("missing.json").to_str().unwrap()]);
    assert!(!out.status.success());
    // The noise table: levels, the output's format and every run's settings before training.
    for (args, named) in [
        (vec!["--levels", "0,-1"], "noise level"),
        (vec!["--out", "noise.csv"], ".json"),
        (
            vec!["--algorithms", "ppo,dqn", "--env", "pendulum"],
            "discrete",
        ),
    ] {
        let mut all = vec!["rl", "noise"];
        all.extend(args);
        let out = rfx(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(named),
            "{all:?}: {err}"
        );
        assert!(!err.contains("φ table of"), "{all:?} trained: {err}");
    }
}

#[test]
fn print_config_shows_settings_that_load_back() {
    let out = rfx(&["rl", "train", "--print-config", "--algorithm", "a-ppo"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("algorithm = \"a-ppo\""), "{text}");
    let dir = cli_dir("rl-print");
    let path = dir.join("printed.toml");
    std::fs::write(&path, text.as_bytes()).unwrap();
    let out = rfx(&[
        "rl",
        "train",
        "--print-config",
        "--config",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout), text);
    // DQN's `double` is the algorithm's: vanilla DQN prints false, Double DQN true.
    for (algorithm, double) in [("dqn", "false"), ("ddqn", "true")] {
        let out = rfx(&["rl", "train", "--print-config", "--algorithm", algorithm]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains(&format!("double = {double}")),
            "{algorithm}: {text}"
        );
    }
}
