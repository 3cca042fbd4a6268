//! Run logs after damage: one small real log, then random files, truncations, byte flips,
//! chunks whose CRC field is wrong while their content is valid, and chunks with a valid CRC
//! but a message that is not JSON or not its type. Properties: reading never panics, `open`
//! refuses every damaged file, and `recover` keeps exactly the verified prefix: the messages
//! of the first chunks, equal to the undamaged log's, with every chunk that ends before the
//! first damaged byte among them; it fails (with a typed log error) only when not even the
//! first chunk, the run's configuration, survived.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use mcap::records::{Record, op};
use proptest::prelude::*;
use rfx_core::explore::{EvaluationSet, Explorer, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::IcemConfig;
use rfx_core::record::{Cause, Recorder, RunLog};
use rfx_core::{Bounds, Error, LogProblem, Result, Step, System};

/// A one-dimensional integrator: bodyless, so its log is small (no `/tf`, `/scene`).
struct Drift {
    x: f64,
}

impl System for Drift {
    fn name(&self) -> &str {
        "drift"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(1)
    }
    fn observation_bounds(&self) -> Bounds {
        Bounds::unbounded(1)
    }
    fn dt(&self) -> f64 {
        0.1
    }
    fn reset(&mut self, _: u64) -> Result<Vec<f64>> {
        self.x = 0.0;
        Ok(vec![0.0])
    }
    fn step(&mut self, a: &[f64]) -> Result<Step> {
        self.x += 0.1 * a[0].clamp(-1.0, 1.0);
        Ok(Step {
            observation: vec![self.x],
            terminated: false,
            reward: None,
        })
    }
}

/// A chunk of the undamaged log: its byte range and the topics of its messages.
struct Chunk {
    start: usize,
    end: usize,
    topics: Vec<String>,
}

/// The undamaged log, read once.
struct Fixture {
    bytes: Vec<u8>,
    full: RunLog,
    chunks: Vec<Chunk>,
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("rfx-damage-{name}-{}.mcap", std::process::id()))
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let mut config = ExplorerConfig {
            episodes: 4,
            steps: 5,
            zero_shot_every: 0,
            ..Default::default()
        };
        config.model.kind = ModelKind::Gp;
        config.mpc.icem = IcemConfig {
            horizon: 3,
            population: 8,
            elites: 2,
            iterations: 1,
            ..Default::default()
        };
        let set = EvaluationSet {
            name: "box".into(),
            inputs: vec![0.0, 0.5, 0.5, -0.5],
            targets: None,
        };
        let mut explorer =
            Explorer::new(config, Box::new(Drift { x: 0.0 }), vec![set], vec![]).unwrap();
        let path = temp("fixture");
        std::fs::remove_file(&path).ok();
        let mut recorder = Recorder::create(&path, &explorer).unwrap();
        let outcome = explorer.run(|event| recorder.record(&event));
        recorder.finish(outcome.as_ref().err()).unwrap();
        let metrics = outcome.unwrap();
        let full = RunLog::open(&path).unwrap();
        assert_eq!(full.episodes, metrics);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        let chunks = layout(&bytes);
        // The configuration, one chunk per episode (flushed at its end), then `/run/end`.
        assert_eq!(chunks.len(), 6);
        Fixture {
            bytes,
            full,
            chunks,
        }
    })
}

/// The chunks of an undamaged file, found with mcap's own record parser and chunk reader.
fn layout(bytes: &[u8]) -> Vec<Chunk> {
    let mut chunks = Vec::new();
    let mut topics: HashMap<u16, String> = HashMap::new();
    let mut at = mcap::MAGIC.len();
    while bytes[at] != op::DATA_END {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        let end = at + 9 + len;
        if let Record::Chunk { header, data } =
            mcap::parse_record(bytes[at], &bytes[at + 9..end]).unwrap()
        {
            let mut chunk = Chunk {
                start: at,
                end,
                topics: Vec::new(),
            };
            for r in mcap::read::ChunkReader::new(header, &data).unwrap() {
                match r.unwrap() {
                    Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    Record::Message { header, .. } => {
                        chunk.topics.push(topics[&header.channel_id].clone());
                    }
                    _ => {}
                }
            }
            chunks.push(chunk);
        }
        at = end;
    }
    chunks
}

/// Checks what `open` and `recover` make of `damaged`, a damaged copy of the fixture.
fn check(name: &str, damaged: &[u8]) -> std::result::Result<(), TestCaseError> {
    let f = fixture();
    prop_assume!(damaged != f.bytes.as_slice());
    let path = temp(name);
    std::fs::write(&path, damaged).unwrap();
    let opened = RunLog::open(&path);
    let recovered = RunLog::recover(&path);
    std::fs::remove_file(&path).ok();
    prop_assert!(opened.is_err(), "open accepted a damaged file");
    // Every chunk ending before the first damaged (or missing) byte is intact.
    let first = (0..f.bytes.len())
        .find(|&i| damaged.get(i) != Some(&f.bytes[i]))
        .unwrap_or(f.bytes.len());
    let intact = f.chunks.iter().take_while(|c| c.end <= first).count();
    let log = match recovered {
        Ok(log) => log,
        Err(Error::Log {
            problem, detail, ..
        }) => {
            prop_assert!(
                matches!(
                    problem,
                    LogProblem::NotMcap | LogProblem::Truncated | LogProblem::Corrupt
                ),
                "{problem}: {detail}"
            );
            prop_assert_eq!(intact, 0, "recovery failed with intact chunks: {}", detail);
            return Ok(());
        }
        Err(e) => return Err(TestCaseError::fail(format!("not a log error: {e}"))),
    };
    let kept = log.truncated.as_ref().map_or(f.chunks.len(), |t| t.chunks);
    prop_assert!(
        kept >= intact.max(1),
        "kept {kept} chunks of {intact} intact"
    );
    prop_assert!(f.chunks[kept - 1].end <= damaged.len());
    // Exactly the messages of the chunks kept, as the undamaged log has them.
    let mut counts: HashMap<&str, usize> = HashMap::new();
    for t in f.chunks[..kept].iter().flat_map(|c| &c.topics) {
        *counts.entry(t.as_str()).or_default() += 1;
    }
    for c in &f.full.channels {
        let n = counts.get(c.topic.as_str()).copied().unwrap_or(0);
        prop_assert_eq!(log.messages(&c.topic), &f.full.messages(&c.topic)[..n]);
    }
    let count = |topic: &str| counts.get(topic).copied().unwrap_or(0);
    let episodes = count("/metrics").min(count("/model"));
    prop_assert_eq!(&log.episodes, &f.full.episodes[..episodes].to_vec());
    if let Some(t) = &log.truncated {
        prop_assert_eq!(t.episodes, episodes);
        let at = t.offset as usize;
        prop_assert!(at >= f.chunks[kept - 1].end);
        // Before the damage the framing is the original's: it stopped at the next chunk.
        if t.record == "chunk" && at < first {
            prop_assert_eq!(at, f.chunks[kept].start);
        }
    }
    Ok(())
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        // The damaged files are data, not code paths: shrinking them says little more.
        max_shrink_iters: 64,
        ..crate::common::proptest_config(cases)
    }
}

proptest! {
    #![proptest_config(config(400))]

    /// Random bytes, with or without the MCAP magic in front: never a log.
    #[test]
    fn random_bytes_are_refused(magic in any::<bool>(), bytes in prop::collection::vec(any::<u8>(), 0..4096)) {
        let mut file = if magic { mcap::MAGIC.to_vec() } else { Vec::new() };
        file.extend(bytes);
        let path = temp("random");
        std::fs::write(&path, &file).unwrap();
        let opened = RunLog::open(&path);
        let recovered = RunLog::recover(&path);
        std::fs::remove_file(&path).ok();
        let typed = |r: &Result<RunLog>| matches!(r, Err(Error::Log { .. }));
        prop_assert!(typed(&opened), "open: {:?}", opened.map(|l| l.path));
        prop_assert!(typed(&recovered), "recover: {:?}", recovered.map(|l| l.path));
    }

    /// The log's first bytes followed by random ones.
    #[test]
    fn a_log_with_a_random_tail_keeps_its_intact_chunks(
        cut in 0.0..1.0f64,
        tail in prop::collection::vec(any::<u8>(), 0..2048),
    ) {
        let f = fixture();
        let mut file = f.bytes[..(cut * f.bytes.len() as f64) as usize].to_vec();
        file.extend(tail);
        check("tail", &file)?;
    }
}

proptest! {
    #![proptest_config(config(1000))]

    /// The log cut anywhere.
    #[test]
    fn a_truncated_log_keeps_its_intact_chunks(cut in 0.0..1.0f64) {
        let f = fixture();
        check("cut", &f.bytes[..(cut * f.bytes.len() as f64) as usize])?;
    }
}

proptest! {
    #![proptest_config(config(2000))]

    /// One to four bytes changed anywhere.
    #[test]
    fn a_log_with_flipped_bytes_keeps_its_intact_chunks(
        flips in prop::collection::vec((0.0..1.0f64, 1..=255u8), 1..=4),
    ) {
        let f = fixture();
        let mut file = f.bytes.clone();
        for (at, xor) in flips {
            let i = (at * file.len() as f64) as usize;
            file[i] ^= xor;
        }
        check("flip", &file)?;
    }
}

proptest! {
    #![proptest_config(config(200))]

    /// A chunk whose records are intact but whose stored CRC is wrong is not trusted: recovery
    /// keeps exactly the chunks before it.
    #[test]
    fn a_chunk_with_a_wrong_crc_and_valid_content_is_not_recovered(
        chunk in 0..6usize,
        xor in 1..=u32::MAX,
    ) {
        let f = fixture();
        let mut file = f.bytes.clone();
        let at = f.chunks[chunk].start + 9 + 24;
        let stored = u32::from_le_bytes(file[at..at + 4].try_into().unwrap());
        file[at..at + 4].copy_from_slice(&(stored ^ xor).to_le_bytes());
        check("crc", &file)?;
        let path = temp("crc-exact");
        std::fs::write(&path, &file).unwrap();
        let recovered = RunLog::recover(&path);
        std::fs::remove_file(&path).ok();
        if chunk == 0 {
            let corrupt = matches!(
                recovered,
                Err(Error::Log { problem: LogProblem::Corrupt, .. })
            );
            prop_assert!(corrupt);
        } else {
            let t = recovered.unwrap().truncated.unwrap();
            prop_assert_eq!(t.chunks, chunk);
            prop_assert_eq!(t.record, "chunk");
            prop_assert_eq!(t.cause, Cause::ChunkCrc { stored: stored ^ xor, computed: stored });
        }
    }
}

/// Every cut within 16 bytes of a record boundary (where framing goes wrong by one), from
/// the magic to the end magic.
#[test]
fn every_cut_near_a_record_boundary_keeps_the_chunks_before_it() {
    let f = fixture();
    let mut boundaries = vec![mcap::MAGIC.len()];
    let mut at = mcap::MAGIC.len();
    while at + 9 <= f.bytes.len() - mcap::MAGIC.len() {
        at += 9 + u64::from_le_bytes(f.bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        boundaries.push(at);
    }
    assert_eq!(
        at,
        f.bytes.len() - mcap::MAGIC.len(),
        "the footer ends before the magic"
    );
    let mut cuts: Vec<usize> = boundaries
        .iter()
        .flat_map(|&b| b.saturating_sub(16)..(b + 16).min(f.bytes.len()))
        .collect();
    cuts.sort_unstable();
    cuts.dedup();
    assert!(cuts.len() > 1000, "{} cuts", cuts.len());
    for cut in cuts {
        check("boundary-cut", &f.bytes[..cut]).unwrap();
    }
}

/// The fixture's messages written again with mcap's writer (so every CRC is valid), one chunk
/// per episode as rfx writes them, after `damage` changed some: the damage is in the content.
fn rewrite(crcs: bool, mut damage: impl FnMut(&str, usize, &mut Vec<u8>)) -> Vec<u8> {
    let f = fixture();
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(None)
        .calculate_chunk_crcs(crcs)
        .profile("")
        .create(&mut out)
        .unwrap();
    let mut ids: HashMap<u16, u16> = HashMap::new();
    let mut seen: HashMap<String, usize> = HashMap::new();
    for m in mcap::MessageStream::new(&f.bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let id = match ids.get(&m.channel.id) {
            Some(&id) => id,
            None => {
                let s = m.channel.schema.as_ref().unwrap();
                let schema = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
                let id = w
                    .add_channel(schema, &topic, "json", &m.channel.metadata)
                    .unwrap();
                ids.insert(m.channel.id, id);
                id
            }
        };
        let n = seen.entry(topic.clone()).or_default();
        let mut data = m.data.to_vec();
        damage(&topic, *n, &mut data);
        *n += 1;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &data,
        )
        .unwrap();
        if topic == "/run/config" || topic == "/metrics" {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

fn read_both(name: &str, bytes: &[u8]) -> (Result<RunLog>, Result<RunLog>) {
    let path: PathBuf = temp(name);
    std::fs::write(&path, bytes).unwrap();
    let out = (RunLog::open(&path), RunLog::recover(&path));
    std::fs::remove_file(Path::new(&path)).ok();
    out
}

fn corrupt(r: Result<RunLog>) -> String {
    match r {
        Err(Error::Log {
            problem: LogProblem::Corrupt,
            detail,
            ..
        }) => detail,
        other => panic!("expected a corrupt log, got {other:?}"),
    }
}

#[test]
fn a_rewritten_log_reads_as_the_original() {
    let f = fixture();
    let (opened, _) = read_both("rewrite", &rewrite(true, |_, _, _| {}));
    let log = opened.unwrap();
    assert_eq!(log.episodes, f.full.episodes);
    assert_eq!(log.count("/trajectory"), f.full.count("/trajectory"));
}

#[test]
fn bad_json_after_intact_episodes_keeps_them() {
    let f = fixture();
    let bytes = rewrite(true, |topic, n, data| {
        if topic == "/metrics" && n == 2 {
            data[0] = b'#';
        }
    });
    let (opened, recovered) = read_both("json", &bytes);
    assert!(corrupt(opened).contains("not JSON"));
    let log = recovered.unwrap();
    assert_eq!(log.episodes, f.full.episodes[..2]);
    let t = log.truncated.clone().unwrap();
    assert_eq!((t.record, t.chunks, t.episodes), ("chunk", 3, 2));
    assert!(
        matches!(&t.cause, Cause::Damaged(why) if why.contains("on /metrics is not JSON")),
        "{t}"
    );
    // Nothing of the damaged chunk is kept: its steps neither.
    assert_eq!(log.count("/trajectory"), 2 * 5);
}

#[test]
fn a_message_failing_its_typed_decode_is_damage_and_the_prefix_stays() {
    let f = fixture();
    let bytes = rewrite(true, |topic, n, data| {
        if topic == "/model" && n == 1 {
            *data = br#"{"episode": "one"}"#.to_vec();
        }
    });
    let (opened, recovered) = read_both("typed", &bytes);
    assert!(corrupt(opened).contains("/model"));
    let log = recovered.unwrap();
    assert_eq!(log.episodes, f.full.episodes[..1]);
    let t = log.truncated.unwrap();
    assert_eq!((t.chunks, t.episodes), (2, 1));
    assert!(t.to_string().contains("not a valid /model message"), "{t}");
}

/// rfx writes a CRC for every chunk; a chunk without one cannot be verified and is refused.
#[test]
fn a_chunk_without_a_crc_is_not_trusted() {
    let (opened, recovered) = read_both("no-crc", &rewrite(false, |_, _, _| {}));
    assert!(corrupt(opened).contains("no CRC"));
    assert!(corrupt(recovered).contains("chunk 0 (byte"));
}
