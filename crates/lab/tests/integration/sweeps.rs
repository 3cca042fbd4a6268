//! Sweeps: the grid a file describes, its errors before anything runs, points run into
//! their own directories, resumed from what is on disk and merged into one table.

use rfx_lab::sweep::{Sweep, SweepDir};
use serde_json::json;

use crate::common::log_dir;

/// Two strategies × two horizons × two seeds of seconds-long pendulum runs.
const SMALL: &str = r#"
[sweep]
name = "small"

[settings]
episodes = 2
steps = 20
zero_shot_every = 0
[settings.model.ensemble]
epochs = 2
hidden = [16]

[axes]
strategy = ["opax", "random"]
seeds = [3, 1]
"mpc.icem.horizon" = [5, 8]
"#;

#[test]
fn the_grid_is_every_combination_in_a_fixed_order_with_its_own_settings() {
    let sweep = Sweep::from_toml("small.toml", SMALL).unwrap();
    assert_eq!(sweep.size().unwrap(), 8);
    let points = sweep.points().unwrap();
    let names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "pendulum-opax-ensemble-mpc.icem.horizon=5-s3",
            "pendulum-opax-ensemble-mpc.icem.horizon=5-s1",
            "pendulum-opax-ensemble-mpc.icem.horizon=8-s3",
            "pendulum-opax-ensemble-mpc.icem.horizon=8-s1",
            "pendulum-random-ensemble-mpc.icem.horizon=5-s3",
            "pendulum-random-ensemble-mpc.icem.horizon=5-s1",
            "pendulum-random-ensemble-mpc.icem.horizon=8-s3",
            "pendulum-random-ensemble-mpc.icem.horizon=8-s1",
        ]
    );
    let p = &points[6];
    assert_eq!(p.index, 6);
    assert_eq!(p.config.mpc.icem.horizon, 8);
    assert_eq!(p.config.seed, 3);
    assert_eq!(p.config.steps, 20);
    assert_eq!(p.config.model.ensemble.hidden, vec![16]);
    assert_eq!(p.values, vec![("mpc.icem.horizon".to_string(), json!(8))]);
    // A nested table of axes is the same grid; the same sweep as a dict reads the same.
    let nested = SMALL.replace(
        "\"mpc.icem.horizon\" = [5, 8]",
        "[axes.mpc.icem]\nhorizon = [5, 8]",
    );
    assert_eq!(Sweep::from_toml("small.toml", &nested).unwrap(), sweep);
    let as_dict = json!({
        "sweep": {"name": "small"},
        "settings": {"episodes": 2, "steps": 20, "zero_shot_every": 0,
                     "model": {"ensemble": {"epochs": 2, "hidden": [16]}}},
        "axes": {"strategy": ["opax", "random"], "seeds": [3, 1], "mpc.icem.horizon": [5, 8]},
    });
    assert_eq!(
        Sweep::from_value("small.toml", as_dict)
            .unwrap()
            .points()
            .unwrap(),
        points
    );
}

/// Bad sweep files: an error naming the axis (or key), before any run.
#[test]
fn a_task_to_explore_on_goes_to_the_strategies_that_plan_one() {
    let text = SMALL
        .replace(
            "zero_shot_every = 0",
            "zero_shot_every = 0\nexploration_task = \"keep-down\"",
        )
        .replace("[\"opax\", \"random\"]", "[\"opax\", \"hucrl\"]");
    let points = Sweep::from_toml("task.toml", &text)
        .unwrap()
        .points()
        .unwrap();
    for p in &points {
        let expected = p
            .config
            .strategy
            .plans_task()
            .then(|| "keep-down".to_string());
        assert_eq!(p.config.exploration_task, expected, "{}", p.name);
    }
    assert!(points.iter().any(|p| p.config.exploration_task.is_some()));
    // A task no strategy of the sweep could plan is still checked by name.
    let unknown = text.replace("\"keep-down\"", "\"keep-up\"");
    let err = Sweep::from_toml("task.toml", &unknown)
        .unwrap()
        .points()
        .unwrap_err()
        .to_string();
    assert!(err.contains("keep-up"), "{err}");
}

#[test]
fn bad_sweeps_name_the_axis_before_anything_runs() {
    let check = |edit: &str, expected: &[&str]| {
        let text = format!("[sweep]\nname = \"bad\"\n[axes]\n{edit}\n");
        let err = Sweep::from_toml("bad.toml", &text)
            .and_then(|s| s.points())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        for want in expected {
            assert!(err.contains(want), "{edit}: {err}");
        }
    };
    check(
        "\"mpc.icem.horizn\" = [5]",
        &["axis `mpc.icem.horizn`", "horizn", "horizon"],
    );
    check("strategy = []", &["axis `strategy` = []", "at least one"]);
    check(
        "\"mpc.icem.horizon\" = [5, \"long\"]",
        &["axis `mpc.icem.horizon` = \"long\"", "integer"],
    );
    check(
        "\"mpc.icem.horizon\" = 5",
        &["axis `mpc.icem.horizon` = 5", "a list"],
    );
    check("strategy = [\"opx\"]", &["axis `strategy`", "opx", "opax"]);
    check("model = [3]", &["axis `model` = 3", "a name"]);
    check(
        "env = [\"acrobot\"]",
        &["axis `env`", "acrobot", "pendulum"],
    );
    check("seeds = 0", &["axis `seeds` = 0", "1..="]);
    check("seeds = [1, 1]", &["seed 1 twice"]);
    check("seeds = [-1]", &["axis `seeds` = -1", "integers ≥ 0"]);
    check(
        "seeds = 1000000000000",
        &["axis `seeds`", "count in 1..=100000"],
    );
    check(
        "seeds = 1000\n\"mpc.icem.horizon\" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 88, 89, 90, 91, 92, 93, 94, 95, 96, 97, 98, 99, 100, 101]",
        &["more than 100000 points"],
    );
    // A value valid alone, bad once merged: the axis is still named.
    check("\"steps\" = [0]", &["axis `steps` = 0"]);
    // The head and tables.
    let err = |text: &str| Sweep::from_toml("h.toml", text).unwrap_err().to_string();
    assert!(err("[axes]\nseeds = 2\n").contains("`sweep.name` missing"));
    assert!(err("[sweep]\nname = \"x\"\nout = \"y\"\n").contains("unknown key `sweep.out`"));
    assert!(err("[sweep]\nname = \"x\"\n[grid]\n").contains("unknown table `grid`"));
    let e = Sweep::from_toml("h.toml", "[sweep]\nname = \"x\"\n[settings]\nepisods = 2\n")
        .unwrap()
        .points()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("h.toml [settings]") && e.contains("episods"),
        "{e}"
    );
    // Two points of one name: a value twice.
    check(
        "\"mpc.icem.horizon\" = [5, 5]",
        &["both named", "horizon=5"],
    );
}

fn without_seconds(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => m
            .into_iter()
            .filter(|(k, _)| !k.ends_with("seconds"))
            .map(|(k, v)| (k, without_seconds(v)))
            .collect(),
        serde_json::Value::Array(a) => a.into_iter().map(without_seconds).collect(),
        v => v,
    }
}

#[test]
fn points_run_into_their_own_directories_and_a_rerun_runs_only_the_missing() {
    let text = SMALL.replace("\"mpc.icem.horizon\" = [5, 8]", "");
    let sweep = Sweep::from_toml("small.toml", &text).unwrap();
    let points = sweep.points().unwrap();
    assert_eq!(points.len(), 4);
    let dir = SweepDir::create(log_dir("sweep-run")).unwrap();
    let mut first = Vec::new();
    for p in &points[..3] {
        let (record, ran) = dir.run_point(&sweep, p, || Ok(())).unwrap();
        assert!(ran);
        assert_eq!(record.episodes.len(), 2);
        assert!(dir.point_dir(p).join("run.mcap").is_file());
        first.push(record);
    }
    // Stopped after three points: the table holds those three.
    let table = dir.write_table(&sweep, &points).unwrap();
    let csv = std::fs::read_to_string(&table).unwrap();
    assert!(
        csv.starts_with("point,env,strategy,model,seed,episode"),
        "{csv}"
    );
    let points_in = |csv: &str| -> Vec<String> {
        let mut v: Vec<String> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect();
        v.dedup();
        v
    };
    assert_eq!(points_in(&csv).len(), 3);
    // Started again: the finished three are read back, the fourth runs.
    let ran: Vec<bool> = points
        .iter()
        .map(|p| dir.run_point(&sweep, p, || Ok(())).unwrap().1)
        .collect();
    assert_eq!(ran, [false, false, false, true]);
    let csv = std::fs::read_to_string(dir.write_table(&sweep, &points).unwrap()).unwrap();
    assert_eq!(points_in(&csv).len(), 4);
    // A point whose run was killed (no metrics, a partial log) runs again from the start,
    // to the bits of the undisturbed run.
    std::fs::remove_file(dir.point_dir(&points[1]).join("metrics.json")).unwrap();
    let (again, ran) = dir.run_point(&sweep, &points[1], || Ok(())).unwrap();
    assert!(ran);
    // The dead attempt's log is kept beside the new one.
    assert!(
        dir.point_dir(&points[1])
            .join("run.attempt1.mcap")
            .is_file()
    );
    assert_eq!(
        without_seconds(serde_json::to_value(&again).unwrap()),
        without_seconds(serde_json::to_value(&first[1]).unwrap())
    );
    // Another sweep's run under a point's name is refused, not reported.
    let other = Sweep::from_toml("other.toml", &text.replace("steps = 20", "steps = 21"))
        .unwrap()
        .points()
        .unwrap();
    let e = dir.finished(&other[0]).unwrap_err().to_string();
    assert!(
        e.contains("other settings") && e.contains(&other[0].name),
        "{e}"
    );
    // An interrupted point leaves no metrics, and the error is the run's.
    std::fs::remove_file(dir.point_dir(&points[2]).join("metrics.json")).unwrap();
    let stop = || {
        Err(rfx_core::Error::Interrupted {
            reason: "test".into(),
        })
    };
    assert!(dir.run_point(&sweep, &points[2], stop).is_err());
    assert!(dir.finished(&points[2]).unwrap().is_none());
}

#[test]
fn an_output_that_is_a_file_is_refused_before_any_run() {
    let d = log_dir("sweep-out");
    let file = d.join("taken");
    std::fs::write(&file, "x").unwrap();
    let e = SweepDir::create(&file).unwrap_err().to_string();
    assert!(e.contains("is a file") && e.contains("taken"), "{e}");
}

#[test]
fn the_shipped_sweep_files_describe_their_grids() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/sweeps");
    let sweep = Sweep::from_file(&root.join("pendulum_small.toml")).unwrap();
    assert_eq!(sweep.points().unwrap().len(), 8);
}
