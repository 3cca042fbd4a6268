//! `rfx explore` and `rfx compare`: settings from preset, file and flags; results tables and
//! files; bad configurations.

use crate::common::{cli_dir, rfx, tiny_config};

#[test]
fn explore_prints_a_table_and_writes_json() {
    let dir = cli_dir("explore");
    let config = tiny_config(&dir);
    let json = dir.join("run.json");
    let out = rfx(&[
        "explore",
        "--config",
        config.to_str().unwrap(),
        "--strategy",
        "orx",
        "--out",
        json.to_str().unwrap(),
        "--log",
        dir.join("run.mcap").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("reference max") && text.contains("explore:"),
        "{text}"
    );
    assert!(dir.join("run.mcap").exists() && text.contains("log: "));
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(runs[0]["config"]["strategy"], "orx");
    assert_eq!(runs[0]["config"]["steps"], 20);
    assert_eq!(runs[0]["episodes"].as_array().unwrap().len(), 2);
    // The flags override the file.
    let printed = rfx(&[
        "explore",
        "--config",
        config.to_str().unwrap(),
        "--steps",
        "33",
        "--print-config",
    ]);
    let toml = String::from_utf8_lossy(&printed.stdout);
    assert!(
        toml.contains("steps = 33") && toml.contains("episodes = 2"),
        "{toml}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn compare_writes_one_csv_for_all_runs() {
    let dir = cli_dir("compare");
    let csv = dir.join("c.csv");
    let out = rfx(&[
        "compare",
        "--strategies",
        "mean,random",
        "--seeds",
        "1",
        "--first-seed",
        "7",
        "--config",
        tiny_config(&dir).to_str().unwrap(),
        "--steps",
        "10",
        "--out",
        csv.to_str().unwrap(),
        "--log",
        dir.join("logs").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("| mean / ensemble | 1 |")
            && summary.contains("| random / ensemble | 1 |"),
        "{summary}"
    );
    let logs = std::fs::read_dir(dir.join("logs")).unwrap().count();
    assert_eq!(logs, 2, "one log per run");
    let text = std::fs::read_to_string(&csv).unwrap();
    // Header + 2 strategies × 2 episodes × 2 evaluation sets.
    assert_eq!(text.lines().count(), 1 + 8, "{text}");
    assert!(text.lines().any(|l| l.starts_with("pendulum,mean,")));
    // The seed column: every run is seed 7.
    assert!(
        text.lines()
            .skip(1)
            .all(|l| l.split(',').nth(3) == Some("7")),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn hucrl_explores_on_the_task_it_is_given() {
    let dir = cli_dir("hucrl");
    let json = dir.join("c.json");
    // One comparison holds both kinds: the task goes to hucrl, not to random.
    let out = rfx(&[
        "compare",
        "--strategies",
        "random,hucrl",
        "--exploration-task",
        "keep-down",
        "--seeds",
        "1",
        "--config",
        tiny_config(&dir).to_str().unwrap(),
        "--steps",
        "10",
        "--out",
        json.to_str().unwrap(),
        "--no-log",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("| hucrl / ensemble | 1 |"), "{summary}");
    // Every episode of every run is shown as it ends, labelled with its run.
    let progress = String::from_utf8_lossy(&out.stderr);
    for run in ["random seed 0", "hucrl seed 0"] {
        for episode in 0..2 {
            let line = format!("{run}: ep  {episode}  n");
            assert!(progress.contains(&line), "{line} in {progress}");
        }
    }
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(runs[0]["config"]["strategy"], "random");
    assert_eq!(
        runs[0]["config"]["exploration_task"],
        serde_json::Value::Null
    );
    assert_eq!(runs[1]["config"]["strategy"], "hucrl");
    assert_eq!(runs[1]["config"]["exploration_task"], "keep-down");
    assert_eq!(runs[1]["episodes"].as_array().unwrap().len(), 2);
    let printed = rfx(&[
        "explore",
        "--strategy",
        "hucrl",
        "--exploration-task",
        "swing-up",
        "--print-config",
    ]);
    let toml = String::from_utf8_lossy(&printed.stdout);
    assert!(toml.contains("exploration_task = \"swing-up\""), "{toml}");
    // Each setting that means nothing exits with status 2 before any run, naming the setting
    // and what is valid.
    let refused = |args: &[&str], says: &str| {
        let out = rfx(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("exploration_task") && err.contains(says),
            "{args:?}: {err}"
        );
    };
    refused(&["explore", "--strategy", "hucrl"], "zero-shot tasks");
    refused(
        &["compare", "--strategies", "opax,hucrl"],
        "zero-shot tasks",
    );
    refused(
        &[
            "explore",
            "--strategy",
            "hucrl",
            "--exploration-task",
            "keep-up",
        ],
        "swing-up, keep-down",
    );
    refused(
        &[
            "explore",
            "--env",
            "cartpole",
            "--strategy",
            "hucrl",
            "--exploration-task",
            "keep-down",
        ],
        "balance, swing-up",
    );
    refused(
        &["explore", "--exploration-task", "keep-down"],
        "reward-free",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_explore_settings_exit_with_a_message() {
    let dir = cli_dir("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "strategy = \"greedy\"\n").unwrap();
    let out = rfx(&["explore", "--config", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown variant `greedy`"));
    // A misspelt key is refused, not skipped: here a safety filter that would silently be off.
    std::fs::write(
        &bad,
        "[mpc.safety]\nbeta = 2.0\n[mpc.safety.filtr]\nhorizon = 30\n[[mpc.safety.constraints]]\n\
         coefficients = [1.0, 0.0, 0.0]\nbound = 1.0\nbuond = 2.0\n",
    )
    .unwrap();
    let out = rfx(&["explore", "--config", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown settings mpc.safety.constraints[0].buond, mpc.safety.filtr"),
        "{err}"
    );
    let out = rfx(&["explore", "--strategy", "greedy"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("valid choices"));
    let out = rfx(&["explore", "--episodes", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("episodes"));
    let out = rfx(&[
        "explore",
        "--config",
        dir.join("missing.toml").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn robust_writes_tables_and_json_and_refuses_bad_settings() {
    let dir = cli_dir("robust");
    let tiny = dir.join("tiny.toml");
    std::fs::write(
        &tiny,
        "eval_episodes = 2\nnoise_reference_episodes = 2\nnoise_levels = [0.0, 1.0]\n\
         scales = [0.5, 1.0]\n[search]\niterations = 2\npopulation = 4\nelites = 2\nsteps = 50\n\
         [adversary]\niterations = 2\npopulation = 4\nelites = 2\nsteps = 50\n",
    )
    .unwrap();
    let json = dir.join("noise.json");
    let out = rfx(&[
        "robust",
        "noise",
        "--config",
        tiny.to_str().unwrap(),
        "--methods",
        "ga",
        "--seeds",
        "1",
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("| φ | 0 | 1 |"), "{stdout}");
    let tables: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(tables[0]["phi"][1][1], 1.0);
    for experiment in ["sweep", "adversary"] {
        let out = rfx(&[
            "robust",
            experiment,
            "--config",
            tiny.to_str().unwrap(),
            "--methods",
            "ars",
            "--seeds",
            "1",
        ]);
        assert!(
            out.status.success(),
            "{experiment}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let csv = dir.join("sweep.csv");
    let out = rfx(&[
        "robust",
        "sweep",
        "--config",
        tiny.to_str().unwrap(),
        "--methods",
        "ars,ga",
        "--seeds",
        "2",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("method,seed,training,parameter,scale,mean_return,std_return\n"));
    // 2 methods × 2 seeds × 2 scales.
    assert_eq!(text.lines().count(), 1 + 8, "{text}");
    // RH-UCRL and EPOpt searched on a learned model, judged on the true cart-pole.
    let model_toml = dir.join("model.toml");
    std::fs::write(
        &model_toml,
        "eval_episodes = 2\nscales = [0.5, 1.0]\n[search]\nsteps = 50\n\
         [adversary]\niterations = 2\npopulation = 4\nelites = 2\nsteps = 50\n\
         [model]\nexplore_episodes = 3\ninducing_points = 20\nstarts = 2\n\
         strategies = [\"rh-ucrl\", \"epopt\"]\n[model.search]\nrounds = 1\n\
         [model.search.agent]\niterations = 2\npopulation = 4\nelites = 2\nsteps = 50\n\
         [model.search.adversary]\niterations = 2\npopulation = 4\nelites = 2\nsteps = 50\n",
    )
    .unwrap();
    let csv = dir.join("model.csv");
    let out = rfx(&[
        "robust",
        "model",
        "--config",
        model_toml.to_str().unwrap(),
        "--methods",
        "cem",
        "--seeds",
        "1",
        "--first-seed",
        "4",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("| rh-ucrl |") && stdout.contains("| epopt |"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("method,seed,strategy,measure,scale,value\n"));
    // 2 strategies × (model value, average, worst case, 2 sweep points).
    assert_eq!(text.lines().count(), 1 + 10, "{text}");
    assert!(text.contains("cem,4,rh-ucrl,worst_case,1,"), "{text}");
    let out = rfx(&["robust", "model", "--seeds", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seeds"));
    std::fs::write(&tiny, "[model]\nbound = -1.0\n").unwrap();
    let out = rfx(&["robust", "model", "--config", tiny.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("robust model bound"));
    std::fs::write(&tiny, "[model.search]\nround = 2\n").unwrap();
    let out = rfx(&["robust", "model", "--config", tiny.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("round"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!out.status.success());
    std::fs::write(&tiny, "adversary_bound = -1.0\n").unwrap();
    let out = rfx(&["robust", "adversary", "--config", tiny.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("adversary_bound"));
    std::fs::write(&tiny, "noise_level = [0.0]\n").unwrap();
    let out = rfx(&["robust", "noise", "--config", tiny.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown setting noise_level"));
    let out = rfx(&["robust", "nois"]);
    assert!(!out.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_preset_is_a_flag_or_a_key_and_the_flag_wins() {
    let printed = |args: &[&str]| {
        let mut all = vec!["explore"];
        all.extend_from_slice(args);
        all.push("--print-config");
        let out = rfx(&all);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let default = printed(&[]);
    let fast = printed(&["--preset", "fast"]);
    assert!(default.contains("reward = \"variance\"") && default.contains("holdout_every = 0"));
    assert!(fast.contains("reward = \"information-gain\"") && fast.contains("holdout_every = 5"));
    let dir = cli_dir("preset");
    let file = dir.join("fast.toml");
    std::fs::write(&file, "preset = \"fast\"\n").unwrap();
    assert_eq!(printed(&["--config", file.to_str().unwrap()]), fast);
    assert_eq!(
        printed(&["--config", file.to_str().unwrap(), "--preset", "default"]),
        default
    );
    let bad = rfx(&["explore", "--preset", "quick", "--print-config"]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("quick") && err.contains("fast"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
