//! MCAP run logs: a round trip reproduces the explorer's metrics exactly; a killed run leaves
//! its finished episodes readable; bad files give the documented errors.
//!
//! Here the killed run, stopped while the `rfx` binary writes its log; the round trip and the
//! bad files are in rfx-lab's tests (`crates/lab/tests/integration/record_log.rs`).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use rfx::core::LogProblem;
use rfx::core::record::RunLog;
use rfx::sim::EnvKind;

use crate::common::{TINY, log_dir, log_error, untimed};

#[test]
fn a_killed_run_leaves_its_finished_episodes_readable() {
    let d = log_dir("kill");
    let config = d.join("tiny.toml");
    std::fs::write(&config, format!("episodes = 8\n{TINY}")).unwrap();
    let path = d.join("killed.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rfx"))
        .args(["explore", "--seed", "4", "--config"])
        .arg(&config)
        .arg("--log")
        .arg(&path)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The progress bar is hidden off a terminal: one line per finished episode.
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let mut finished = 0;
    for line in stderr.lines() {
        if line.unwrap().starts_with("episode") {
            finished += 1;
            if finished == 3 {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert_eq!(finished, 3);
    assert!(!path.exists(), "the run never finished");
    let part = rfx_core::record::part_path(&path);
    assert_eq!(
        log_error(RunLog::open(&part).unwrap_err()),
        LogProblem::Truncated
    );
    let log = RunLog::recover(&path).unwrap();
    assert_eq!(log.end, None);
    let k = log.episodes.len();
    assert!((3..8).contains(&k), "{k} episodes recovered");
    // They are exactly the first k episodes of the same run left to finish.
    let full = rfx_lab::run(EnvKind::Pendulum, log.config().unwrap(), None, |_| {}).unwrap();
    assert_eq!(untimed(&log.episodes), untimed(&full.episodes[..k]));
    // `rfx inspect --recover` reads it too; without --recover it refuses.
    let out = Command::new(env!("CARGO_BIN_EXE_rfx"))
        .args(["inspect", "--recover"])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("unfinished") && text.contains(&format!("[episodes] {k} complete")));
    let out = Command::new(env!("CARGO_BIN_EXE_rfx"))
        .arg("inspect")
        .arg(&part)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("truncated"));
    std::fs::remove_dir_all(&d).ok();
}
