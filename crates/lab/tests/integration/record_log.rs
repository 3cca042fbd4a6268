//! MCAP run logs: a round trip reproduces the explorer's metrics exactly; a killed run leaves
//! its finished episodes readable; bad files give the documented errors.
//!
//! The killed run, stopped while the `rfx` binary writes its log, is in the root package's
//! CLI tests (`tests/cli/record_log.rs`).

use std::path::{Path, PathBuf};

use rfx_core::LogProblem;
use rfx_core::record::{RunEnd, RunLog};
use rfx_lab::LogTarget;
use rfx_sim::EnvKind;

use crate::common::{log_dir, log_error, rfx_error, tiny};

#[test]
fn a_log_read_back_reproduces_the_metrics_exactly() {
    let d = log_dir("roundtrip");
    let path = d.join("run.mcap");
    let r = rfx_lab::run(
        EnvKind::Pendulum,
        tiny(3),
        Some(&LogTarget::file(&path)),
        |_| {},
    )
    .unwrap();
    assert_eq!(r.log.as_deref(), Some(path.as_path()));
    assert!(!rfx_core::record::part_path(&path).exists());
    let log = RunLog::open(&path).unwrap();
    assert_eq!(log.episodes, r.episodes, "bit-exact round trip");
    assert_eq!(log.end, Some(RunEnd::Completed));
    assert_eq!(log.system(), "pendulum");
    assert_eq!(log.config().unwrap(), r.config);
    assert_eq!(
        log.header["tasks"],
        serde_json::json!(["swing-up", "keep-down"])
    );
    // One transition, plan, pose per step; uncertainty once a model exists (after episode 0).
    for topic in ["/trajectory", "/plan", "/tf", "/scene"] {
        assert_eq!(log.count(topic), 75, "{topic}");
    }
    assert_eq!(log.count("/uncertainty"), 50);
    assert_eq!(log.count("/metrics"), 3);
    // Log time is simulated time, monotonic on every channel.
    for c in &log.channels {
        let times: Vec<f64> = log.messages(&c.topic).iter().map(|m| m.0).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{}", c.topic);
    }
    let last = log.messages("/trajectory").last().unwrap();
    assert!((last.0 - 75.0 * 0.05).abs() < 1e-9);
    // The trajectory is the real one: each step's observation is the previous step's next.
    let steps = log.messages("/trajectory");
    for w in steps.windows(2) {
        if w[0].1["episode"] == w[1].1["episode"] {
            assert_eq!(w[0].1["next_observation"], w[1].1["observation"]);
        }
    }
    // The prediction error is next − observation − predicted Δs.
    let u = &log.messages("/uncertainty")[0].1;
    let t = steps
        .iter()
        .find(|m| m.1["episode"] == u["episode"] && m.1["step"] == u["step"])
        .unwrap();
    for j in 0..3 {
        let expect = t.1["next_observation"][j].as_f64().unwrap()
            - t.1["observation"][j].as_f64().unwrap()
            - u["predicted_delta"][j].as_f64().unwrap();
        assert!((u["prediction_error"][j].as_f64().unwrap() - expect).abs() < 1e-12);
    }
    // Every message has the keys of the (derived) schema stored with its channel.
    let bytes = std::fs::read(&path).unwrap();
    let mut topics = std::collections::BTreeSet::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let stored = m.channel.schema.as_ref().unwrap();
        let schema: serde_json::Value = serde_json::from_slice(&stored.data).unwrap();
        let message: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let topic = &m.channel.topic;
        assert_eq!(schema["title"], stored.name.as_str(), "{topic}");
        let properties: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        let keys: Vec<&String> = message.as_object().unwrap().keys().collect();
        assert_eq!(properties, keys, "{topic}");
        for r in schema["required"].as_array().unwrap() {
            assert!(message.get(r.as_str().unwrap()).is_some(), "{topic}: {r}");
        }
        topics.insert(topic.clone());
    }
    assert_eq!(topics.len(), log.channels.len());
    std::fs::remove_dir_all(&d).ok();
}

fn finished_log(d: &Path) -> PathBuf {
    let path = d.join("good.mcap");
    rfx_lab::run(
        EnvKind::Pendulum,
        tiny(2),
        Some(&LogTarget::file(&path)),
        |_| {},
    )
    .unwrap();
    path
}

#[test]
fn bad_files_give_the_documented_errors() {
    let d = log_dir("bad");
    let good = finished_log(&d);
    let bytes = std::fs::read(&good).unwrap();

    let text = d.join("notes.mcap");
    std::fs::write(&text, "episode,max\n0,1.0\n").unwrap();
    assert_eq!(
        log_error(RunLog::open(&text).unwrap_err()),
        LogProblem::NotMcap
    );
    assert_eq!(
        log_error(RunLog::open(&d.join("missing.mcap")).unwrap_err()),
        LogProblem::Read
    );

    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert_eq!(
        log_error(RunLog::open(&cut).unwrap_err()),
        LogProblem::Truncated
    );
    let recovered = RunLog::recover(&cut).unwrap();
    assert!(recovered.episodes.len() <= 2);

    // Damage inside the data section: a chunk fails its CRC or its decompression.
    let mut damaged = bytes.clone();
    let mid = damaged.len() / 2;
    for b in &mut damaged[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let broken = d.join("broken.mcap");
    std::fs::write(&broken, &damaged).unwrap();
    assert_eq!(
        log_error(RunLog::open(&broken).unwrap_err()),
        LogProblem::Corrupt
    );

    // A file from a newer log schema.
    let newer = d.join("newer.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&newer).unwrap(),
        ))
        .unwrap();
        let schema = w.add_schema("rfx.RunConfig", "jsonschema", b"{}").unwrap();
        let meta = std::collections::BTreeMap::from([(
            "rfx_schema_version".to_string(),
            "99".to_string(),
        )]);
        let channel = w.add_channel(schema, "/run/config", "json", &meta).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: 1,
                log_time: 0,
                publish_time: 0,
            },
            br#"{"schema_version": 99}"#,
        )
        .unwrap();
        w.finish().unwrap();
    }
    assert_eq!(
        log_error(RunLog::open(&newer).unwrap_err()),
        LogProblem::NewerSchema
    );

    // A log that cannot be created stops the run before any compute; an existing file is
    // never overwritten.
    let blocked = text.join("run.mcap"); // a path under a regular file
    assert_eq!(
        rfx_error(
            rfx_lab::run(
                EnvKind::Pendulum,
                tiny(2),
                Some(&LogTarget::file(&blocked)),
                |_| { panic!("no episode may run") }
            )
            .err()
            .unwrap()
        ),
        LogProblem::Create
    );
    assert_eq!(
        rfx_error(
            rfx_lab::run(
                EnvKind::Pendulum,
                tiny(2),
                Some(&LogTarget::file(&good)),
                |_| { panic!("no episode may run") }
            )
            .err()
            .unwrap()
        ),
        LogProblem::Create
    );
    assert_eq!(std::fs::read(&good).unwrap(), bytes);
    std::fs::remove_dir_all(&d).ok();
}
