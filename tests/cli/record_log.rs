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

use crate::common::{TINY, log_dir, log_error, rfx, untimed};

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
        if line.unwrap().starts_with("ep ") {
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

/// A finished 3-episode log (20 steps each) and its bytes.
fn three_episodes(d: &std::path::Path) -> (std::path::PathBuf, Vec<u8>) {
    let config = d.join("three.toml");
    std::fs::write(
        &config,
        "episodes = 3\nsteps = 20\nzero_shot_every = 0\n[model.ensemble]\nhidden = [8]\n\
         epochs = 3\n[mpc.icem]\nhorizon = 5\npopulation = 20\nelites = 4\niterations = 2\n",
    )
    .unwrap();
    let path = d.join("three.mcap");
    let out = rfx(&[
        "explore",
        "--config",
        config.to_str().unwrap(),
        "--log",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The run's time split, in one line after the table.
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("time: plan ") && stdout.contains("logging"),
        "{stdout}"
    );
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

/// Byte offsets of the chunk records of an undamaged log.
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 8;
    while bytes[at] != 0x0f {
        if bytes[at] == 0x06 {
            out.push(at);
        }
        at += 9 + u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
    }
    out
}

/// `rfx inspect --recover` on `bytes`, which `rfx inspect` must refuse as corrupt.
fn inspect_damaged(d: &std::path::Path, name: &str, bytes: &[u8]) -> String {
    let path = d.join(name);
    std::fs::write(&path, bytes).unwrap();
    let strict = rfx(&["inspect", path.to_str().unwrap()]);
    assert_eq!(strict.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&strict.stderr).contains("corrupt"));
    let out = rfx(&["inspect", "--recover", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The `/trajectory` line of `rfx inspect`'s channel table: its message count.
fn trajectory_count(text: &str) -> usize {
    let line = text.lines().find(|l| l.starts_with("/trajectory")).unwrap();
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

#[test]
fn inspect_recover_shows_only_the_prefix_before_a_chunk_with_a_wrong_crc() {
    let d = log_dir("bad-crc");
    let (_, bytes) = three_episodes(&d);
    // Chunk 0 holds the configuration, chunk k episode k − 1; chunk 2's records stay valid
    // JSON, only its stored CRC changes.
    let chunk = chunk_offsets(&bytes)[2];
    let mut damaged = bytes.clone();
    damaged[chunk + 9 + 24] ^= 0x01;
    let text = inspect_damaged(&d, "crc.mcap", &damaged);
    assert!(
        text.contains(&format!(
            "recovery stopped at chunk 2 (byte {chunk}): CRC mismatch"
        )),
        "{text}"
    );
    assert!(
        text.contains("kept 2 chunks, 1 complete episode\n"),
        "{text}"
    );
    assert!(text.contains("[episodes] 1 complete"), "{text}");
    assert_eq!(
        trajectory_count(&text),
        20,
        "only the first episode's steps: {text}"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// `bytes`' messages written again by mcap's writer (every CRC valid, one chunk per episode
/// as rfx writes them), the first message of `topic` in `episode` replaced by `data`.
fn rewritten(bytes: &[u8], topic: &str, episode: usize, data: &[u8]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(None)
        .create(&mut out)
        .unwrap();
    let mut ids = std::collections::HashMap::new();
    let mut seen = 0;
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let s = m.channel.schema.as_ref().unwrap();
            let schema = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
            w.add_channel(schema, &m.channel.topic, "json", &m.channel.metadata)
                .unwrap()
        });
        let mut payload = m.data.to_vec();
        if m.channel.topic == topic {
            if seen == episode {
                payload = data.to_vec();
            }
            seen += 1;
        }
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &payload).unwrap();
        if m.channel.topic == "/run/config" || m.channel.topic == "/metrics" {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

#[test]
fn inspect_recover_keeps_the_episodes_before_a_message_that_is_not_json() {
    let d = log_dir("bad-json");
    let (_, bytes) = three_episodes(&d);
    let damaged = rewritten(&bytes, "/metrics", 2, b"{\"episode\": 2, oops");
    let text = inspect_damaged(&d, "json.mcap", &damaged);
    assert!(text.contains("recovery stopped at chunk 3 (byte"), "{text}");
    assert!(text.contains("on /metrics is not JSON"), "{text}");
    assert!(text.contains("[episodes] 2 complete"), "{text}");
    assert_eq!(trajectory_count(&text), 40, "{text}");
    // The same messages, undamaged, read as the original.
    let path = d.join("same.mcap");
    std::fs::write(&path, rewritten(&bytes, "/metrics", 99, b"")).unwrap();
    let log = RunLog::open(&path).unwrap();
    assert_eq!(log.episodes.len(), 3);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn inspect_timing_splits_each_episode_into_its_parts() {
    let d = log_dir("timing");
    let (path, _) = three_episodes(&d);
    let out = rfx(&["inspect", "--timing", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].ends_with("seconds per episode"), "{text}");
    for part in ["plan", "fit", "evaluate", "zero-shot", "logging", "other"] {
        assert!(lines[1].contains(part), "{text}");
    }
    // One row per episode and the run's total; each row's parts add up to its whole.
    assert_eq!(lines.len(), 2 + 3 + 1, "{text}");
    let log = RunLog::open(&path).unwrap();
    for (row, m) in lines[2..5].iter().zip(&log.episodes) {
        let cells: Vec<f64> = row
            .split_whitespace()
            .map(|c| c.trim_end_matches('%').parse().unwrap())
            .collect();
        assert_eq!(cells[0] as usize, m.episode);
        let parts: f64 = cells[2..].iter().step_by(2).sum();
        assert!((parts - cells[1]).abs() <= 0.03, "{row}");
        assert!(m.seconds >= m.plan_seconds + m.fit_seconds + m.evaluation_seconds);
        assert!(m.event_seconds > 0.0, "the log's own recording is timed");
    }
    assert!(lines[5].trim_start().starts_with("all"));
    std::fs::remove_dir_all(&d).ok();
}
