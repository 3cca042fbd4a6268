//! Outputs a run cannot lose: every output path is checked before the first step, a stopped
//! run still writes what it finished, and runs started at once never collide on log names.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use rfx::core::record::{RunEnd, RunLog};

use crate::common::{TINY, log_dir, rfx, tiny_config};

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn bad_output_paths_are_refused_before_the_first_step() {
    let d = log_dir("outputs-refused");
    let config = tiny_config(&d);
    let file = d.join("a-file");
    std::fs::write(&file, "").unwrap();
    let log = d.join("run.mcap");
    for (out, says) in [
        (d.clone(), "is a directory".to_string()),
        (d.join("metrics.txt"), "unknown format .txt".to_string()),
        (
            file.join("metrics.json"),
            "cannot create its directory".to_string(),
        ),
    ] {
        for extra in [vec!["--log", log.to_str().unwrap()], vec!["--no-log"]] {
            let mut args = vec!["explore", "--config", config.to_str().unwrap()];
            args.extend(["--out", out.to_str().unwrap()]);
            args.extend(&extra);
            let o = rfx(&args);
            let text = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{text}");
            assert!(text.contains(&format!("--out {}", out.display())), "{text}");
            assert!(text.contains(&says), "{text}");
            assert!(
                !text.contains("exploring"),
                "refused before the run: {text}"
            );
            assert!(!log.exists() && !rfx_core::record::part_path(&log).exists());
        }
    }
    let o = rfx(&[
        "compare",
        "--config",
        config.to_str().unwrap(),
        "--seeds",
        "1",
        "--strategies",
        "random",
        "--no-log",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is a directory"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn ctrl_c_finishes_the_log_as_interrupted_and_writes_the_metrics() {
    let d = log_dir("outputs-interrupt");
    let config = d.join("long.toml");
    std::fs::write(&config, format!("episodes = 200\n{TINY}")).unwrap();
    let log = d.join("run.mcap");
    let out = d.join("metrics.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rfx"))
        .args(["explore", "--seed", "3", "--config"])
        .arg(&config)
        .arg("--log")
        .arg(&log)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = 0;
    for line in lines.by_ref() {
        if line.unwrap().starts_with("ep ") {
            seen += 1;
            if seen == 2 {
                break;
            }
        }
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains("interrupted")), "{rest:?}");
    // The log is finished (no .part), says why it stopped, and holds the finished episodes.
    assert!(!rfx_core::record::part_path(&log).exists());
    let read = RunLog::open(&log).unwrap();
    let Some(RunEnd::Failed(why)) = &read.end else {
        panic!("{:?}", read.end);
    };
    assert!(why.contains("interrupted"), "{why}");
    let k = read.episodes.len();
    assert!((2..200).contains(&k), "{k} episodes");
    // --out has the same episodes.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json[0]["episodes"].as_array().unwrap().len(), k);
    std::fs::remove_dir_all(&d).ok();
}

fn spawn_explore(dir: &Path, config: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rfx"))
        .current_dir(dir)
        .args(["explore", "--seed", "1", "--config"])
        .arg(config)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn runs_started_at_once_get_distinct_valid_logs() {
    let d = log_dir("outputs-parallel");
    let config = tiny_config(&d);
    // Same system, strategy and seed, started in the same second: the same dated name.
    let children: Vec<_> = (0..4).map(|_| spawn_explore(&d, &config)).collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    // Two comparisons into one log directory at once.
    let logs = d.join("compare-logs");
    let compares: Vec<_> = (0..2)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_rfx"))
                .args([
                    "compare",
                    "--strategies",
                    "random",
                    "--seeds",
                    "2",
                    "--config",
                ])
                .arg(&config)
                .arg("--log")
                .arg(&logs)
                .arg("--out")
                .arg(d.join(format!("compare{k}.csv")))
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in compares {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
    for (dir, runs) in [(d.join("runs"), 4), (logs, 4)] {
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        names.sort();
        assert_eq!(names.len(), runs, "{names:?}");
        for path in &names {
            assert_eq!(path.extension().unwrap(), "mcap", "{}", path.display());
            let log = RunLog::open(path).unwrap();
            assert_eq!(log.end, Some(RunEnd::Completed));
            assert_eq!(log.episodes.len(), 2);
        }
    }
    std::fs::remove_dir_all(&d).ok();
}
