//! Reading run logs back: strict for finished files, lenient for crashed ones.
//!
//! Both modes walk the file's records in order and accept a chunk only as a whole, once its
//! integrity is verified: the record's framing and header fields are consistent, it has a CRC,
//! it decompresses to exactly its stated size with that CRC, every record inside decodes, every
//! message is JSON and the per-episode messages decode as their types. Reading stops at the
//! first record that fails; recovery keeps what was accepted before it (the intact prefix),
//! strict reading fails. A finished file must also pass its data-section and summary CRCs, so
//! strict reading refuses damage anywhere in it, including records recovery does not use
//! (message indexes, the summary).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;
use serde_json::Value;

use super::message::{self, ModelFit};
use super::schema::SCHEMA_VERSION;
use super::{log_error, part_path};
use crate::error::{LogProblem, Result};
use crate::explore::{EpisodeMetrics, ExplorerConfig};

/// Per-channel statistics of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelStats {
    /// The topic.
    pub topic: String,
    /// The schema's name.
    pub schema: String,
    /// Messages read.
    pub messages: usize,
    /// Log time of the first and the last message (simulated seconds).
    pub first_time: f64,
    /// See `first_time`.
    pub last_time: f64,
}

/// How a run ended, from its `/run/end` message.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEnd {
    /// Every episode ran.
    Completed,
    /// The run stopped with this error.
    Failed(String),
}

/// Where and why recovery stopped before the end of a log's data section; see
/// [`RunLog::truncated`]. Everything before `offset` was verified and kept, nothing from
/// `offset` on was used.
#[derive(Debug, Clone, PartialEq)]
pub struct Truncation {
    /// Byte offset of the record that failed (the file's length when it ends between records).
    pub offset: u64,
    /// The record there: `"chunk"`, `"message index"`, … or `"end of file"`.
    pub record: &'static str,
    /// Chunks kept; when the record that failed is a chunk, also its index (from 0).
    pub chunks: usize,
    /// Complete episodes kept (both their `/model` and `/metrics` messages verified).
    pub episodes: usize,
    /// Why the record failed.
    pub cause: Cause,
}

/// Why a record of a log failed its verification; see [`Truncation`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Cause {
    /// The file ends inside this record or before the data end record: the writer did not
    /// finish (or a length field is damaged).
    Ends(String),
    /// The chunk's records do not match its CRC.
    ChunkCrc {
        /// The CRC the chunk header stores.
        stored: u32,
        /// The CRC of the chunk's decompressed records.
        computed: u32,
    },
    /// The chunk has no CRC (0). rfx writes one for every chunk, so a chunk without one cannot
    /// be verified and is not trusted.
    NoChunkCrc,
    /// The record does not parse or decompress, or one of its messages is not JSON or not its
    /// channel's type.
    Damaged(String),
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Cause::Ends(detail) | Cause::Damaged(detail) => f.write_str(detail),
            Cause::ChunkCrc { stored, computed } => write!(
                f,
                "CRC mismatch: the chunk stores {stored:#010x}, its records hash to {computed:#010x}"
            ),
            Cause::NoChunkCrc => f.write_str("the chunk has no CRC, so it cannot be verified"),
        }
    }
}

impl Truncation {
    /// The record that failed and its byte offset, e.g. `chunk 3 (byte 66040)`.
    fn place(&self) -> String {
        if self.record == "chunk" {
            format!("chunk {} (byte {})", self.chunks, self.offset)
        } else {
            format!("the {} at byte {}", self.record, self.offset)
        }
    }
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let plural = |n: usize, one: &str, many: &str| {
            if n == 1 {
                format!("1 {one}")
            } else {
                format!("{n} {many}")
            }
        };
        write!(
            f,
            "stopped at {}: {}; kept {}, {}",
            self.place(),
            self.cause,
            plural(self.chunks, "chunk", "chunks"),
            plural(self.episodes, "complete episode", "complete episodes")
        )
    }
}

/// A run log read into memory; see the [module documentation](super).
#[derive(Debug, Clone)]
pub struct RunLog {
    /// The file read.
    pub path: PathBuf,
    /// The `/run/config` message: schema version, rfx version, seed, system, model, tasks and
    /// the full configuration under `"config"`.
    pub header: Value,
    /// Every complete episode's metrics, as the explorer returned them.
    pub episodes: Vec<EpisodeMetrics>,
    /// Per-channel statistics, in topic order.
    pub channels: Vec<ChannelStats>,
    /// `None` when the file has no `/run/end` (the writer did not finish).
    pub end: Option<RunEnd>,
    /// Where and why recovery stopped before the data end record (`None` when every record
    /// up to it was verified, and always `None` from [`RunLog::open`]).
    pub truncated: Option<Truncation>,
    messages: BTreeMap<String, Vec<(f64, Value)>>,
}

impl RunLog {
    /// Reads a finished log. A file that ends early is [`LogProblem::Truncated`] (read it
    /// with [`RunLog::recover`]); damage anywhere in it is [`LogProblem::Corrupt`].
    pub fn open(path: &Path) -> Result<Self> {
        Self::read(path, false)
    }

    /// Reads a log, finished or not (a crashed run's `NAME.part`, or `NAME` when only
    /// `NAME.part` exists), up to its first damaged or missing record: the chunks before it
    /// that pass every check (see the [module documentation](self)) and the complete
    /// episodes in them. [`RunLog::truncated`] says where and why reading stopped. Fails only
    /// when not even the first chunk (the run's configuration) can be verified, or the log is
    /// from a newer log schema.
    pub fn recover(path: &Path) -> Result<Self> {
        let part = part_path(path);
        if !path.exists() && part.exists() {
            return Self::read(&part, true);
        }
        Self::read(path, true)
    }

    fn read(path: &Path, recover: bool) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| log_error(path, LogProblem::Read, e))?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(log_error(
                path,
                LogProblem::NotMcap,
                "the file does not start with the MCAP magic bytes",
            ));
        }
        let finished = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
        if !finished && !recover {
            return Err(log_error(
                path,
                LogProblem::Truncated,
                "no footer: the writer did not finish (crashed or still running); \
                 use recovery (`rfx inspect --recover`) to read its complete episodes",
            ));
        }
        let mut walk = Walk::new(path);
        let stop = walk.data_section(&bytes)?;
        // Strict reading refuses any damage; recovery only damage before the first chunk is
        // kept, when the log has not even its configuration.
        let fatal = |t: &Truncation| {
            let (problem, hint) = match (&t.cause, finished) {
                (Cause::Ends(_), false) => (LogProblem::Truncated, ""),
                _ if recover => (LogProblem::Corrupt, ": nothing before it to recover"),
                _ => (
                    LogProblem::Corrupt,
                    "; recovery (`rfx inspect --recover`) reads the records before it",
                ),
            };
            log_error(path, problem, format!("{}: {}{hint}", t.place(), t.cause))
        };
        let truncated = match stop {
            Some(t) if !recover || walk.chunks == 0 => return Err(fatal(&t)),
            Some(t) => Some(t),
            None => {
                if !recover {
                    whole_file_crcs(&bytes).map_err(|e| log_error(path, LogProblem::Corrupt, e))?;
                }
                None
            }
        };
        walk.finish(truncated)
    }

    /// The messages of `topic` with their log times (simulated seconds), in file order.
    pub fn messages(&self, topic: &str) -> &[(f64, Value)] {
        self.messages.get(topic).map_or(&[], |m| m.as_slice())
    }

    /// How many messages `topic` has.
    pub fn count(&self, topic: &str) -> usize {
        self.messages(topic).len()
    }

    /// The explorer configuration the run used.
    pub fn config(&self) -> Result<ExplorerConfig> {
        serde_json::from_value(self.header["config"].clone())
            .map_err(|e| log_error(&self.path, LogProblem::Corrupt, format!("/run/config: {e}")))
    }

    /// The system's name, from `/run/config`.
    pub fn system(&self) -> &str {
        self.header["system"]["name"].as_str().unwrap_or("")
    }
}

/// The largest record or decompressed chunk read. rfx's chunks close at 256 KiB; the bound
/// keeps a damaged size field from allocating without limit.
const RECORD_LIMIT: usize = 1 << 28;

/// Bytes of a record's opcode and length.
const FRAME: usize = 9;

/// A channel as its chunk declared it.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    topic: String,
    schema_id: u16,
}

/// A schema record: name, encoding and data.
type Schema = (String, String, Vec<u8>);

/// What a verified chunk adds to the log.
#[derive(Default)]
struct Content {
    schemas: Vec<(u16, Schema)>,
    channels: Vec<(u16, Channel)>,
    messages: Vec<(String, f64, Value)>,
    fits: Vec<ModelFit>,
    metrics: Vec<message::EpisodeMetrics>,
}

/// The records accepted so far by one pass over a file.
struct Walk<'p> {
    path: &'p Path,
    schemas: HashMap<u16, Schema>,
    channels: HashMap<u16, Channel>,
    messages: BTreeMap<String, Vec<(f64, Value)>>,
    fits: Vec<ModelFit>,
    metrics: Vec<message::EpisodeMetrics>,
    chunks: usize,
}

impl<'p> Walk<'p> {
    fn new(path: &'p Path) -> Self {
        Walk {
            path,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            messages: BTreeMap::new(),
            fits: Vec::new(),
            metrics: Vec::new(),
            chunks: 0,
        }
    }

    fn episodes(&self) -> usize {
        self.fits.len().min(self.metrics.len())
    }

    /// Reads the data section record by record up to its data end record, accepting each
    /// verified chunk; returns where it stopped early, if it did. Fails only on a log from a
    /// newer schema (not damage: this rfx cannot read it).
    fn data_section(&mut self, bytes: &[u8]) -> Result<Option<Truncation>> {
        let mut offset = mcap::MAGIC.len();
        let mut first = true;
        loop {
            let rest = &bytes[offset..];
            let stop = |this: &Self, record: &'static str, cause: Cause| {
                Ok(Some(Truncation {
                    offset: offset as u64,
                    record,
                    chunks: this.chunks,
                    episodes: this.episodes(),
                    cause,
                }))
            };
            if rest.is_empty() {
                let cause = Cause::Ends(
                    "the file ends without a data end record: the writer did not finish".into(),
                );
                return stop(self, "end of file", cause);
            }
            let Some((opcode, length)) = frame(rest) else {
                let cause = Cause::Ends(format!(
                    "the file ends inside a record's opcode and length ({} of {FRAME} bytes)",
                    rest.len()
                ));
                return stop(self, "end of file", cause);
            };
            let name = record_name(opcode);
            let available = rest.len() - FRAME;
            let Some(length) = usize::try_from(length).ok().filter(|&n| n <= available) else {
                let cause = Cause::Ends(format!(
                    "the {name} record needs {length} bytes, the file has {available} after \
                     its opcode and length"
                ));
                return stop(self, name, cause);
            };
            let record = &rest[..FRAME + length];
            let body = &record[FRAME..];
            let checked = match opcode {
                op::HEADER if first => header(body),
                _ if first => Err(Cause::Damaged(format!(
                    "the first record is a {name} record, not the header"
                ))),
                op::CHUNK => match self.chunk(record, body)? {
                    Ok(content) => {
                        self.accept(content);
                        Ok(())
                    }
                    Err(cause) => Err(cause),
                },
                op::MESSAGE_INDEX => message_index(body),
                op::DATA_END => {
                    return data_end(body).map_or_else(|c| stop(self, name, c), |()| Ok(None));
                }
                _ => Err(Cause::Damaged(format!(
                    "a {name} record (opcode {opcode:#04x}) in the data section, where rfx \
                     writes only its header, chunks and their message indexes"
                ))),
            };
            if let Err(cause) = checked {
                return stop(self, name, cause);
            }
            first = false;
            offset += record.len();
        }
    }

    /// Verifies one chunk record (`record` whole, `body` after its opcode and length) against
    /// the records accepted so far, and returns what it adds; `Err` inside when the chunk is
    /// damaged, outside for a newer log schema.
    fn chunk(&self, record: &[u8], body: &[u8]) -> Result<std::result::Result<Content, Cause>> {
        let damaged = |what: String| Ok(Err(Cause::Damaged(what)));
        let header = match mcap::parse_record(op::CHUNK, body) {
            Ok(Record::Chunk { header, .. }) => header,
            Ok(_) => return damaged("the chunk record does not parse as a chunk".into()),
            Err(e) => return damaged(format!("the chunk header does not parse: {e}")),
        };
        let expected = 40 + header.compression.len() as u64;
        if expected.checked_add(header.compressed_size) != Some(body.len() as u64) {
            return damaged(format!(
                "the chunk record is {} bytes, its header says {expected} + {}",
                body.len(),
                header.compressed_size
            ));
        }
        if header.uncompressed_crc == 0 {
            return Ok(Err(Cause::NoChunkCrc));
        }
        // mcap's reader decompresses the chunk and checks its CRC before it yields any record
        // (`prevalidate_chunk_crcs`), so nothing below sees unverified bytes.
        let options = LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT);
        let mut inner = Vec::new();
        let scanned = scan(record, options, |opcode, data| {
            mcap::parse_record(opcode, data).map(|r| inner.push(r.into_owned()))
        });
        match scanned {
            Ok(()) => {}
            Err(mcap::McapError::BadChunkCrc { saved, calculated }) => {
                return Ok(Err(Cause::ChunkCrc {
                    stored: saved,
                    computed: calculated,
                }));
            }
            Err(e) => return damaged(format!("the chunk does not decompress or decode: {e}")),
        }
        let mut content = Content::default();
        let (mut first_time, mut last_time) = (u64::MAX, 0);
        for (i, r) in inner.into_iter().enumerate() {
            match r {
                Record::Schema { header, data } => {
                    let schema = (header.name, header.encoding, data.into_owned());
                    let known = self.schemas.get(&header.id).or_else(|| {
                        content
                            .schemas
                            .iter()
                            .find(|s| s.0 == header.id)
                            .map(|s| &s.1)
                    });
                    if header.id == 0 || known.is_some_and(|k| *k != schema) {
                        return damaged(format!(
                            "schema {} (record {i} of the chunk) is 0 or redefined",
                            header.id
                        ));
                    }
                    content.schemas.push((header.id, schema));
                }
                Record::Channel(c) => {
                    if let Some(v) = c.metadata.get("rfx_schema_version") {
                        check_version(self.path, v.parse::<u64>().ok())?;
                    }
                    let schema_known = c.schema_id == 0
                        || self.schemas.contains_key(&c.schema_id)
                        || content.schemas.iter().any(|s| s.0 == c.schema_id);
                    let channel = Channel {
                        topic: c.topic,
                        schema_id: c.schema_id,
                    };
                    let known = self
                        .channels
                        .get(&c.id)
                        .or_else(|| content.channels.iter().find(|k| k.0 == c.id).map(|k| &k.1));
                    if !schema_known || known.is_some_and(|k| *k != channel) {
                        return damaged(format!(
                            "channel {} (record {i} of the chunk) has an unknown schema or is \
                             redefined",
                            c.id
                        ));
                    }
                    content.channels.push((c.id, channel));
                }
                Record::Message { header: m, data } => {
                    let topic = self
                        .channels
                        .get(&m.channel_id)
                        .or_else(|| {
                            content
                                .channels
                                .iter()
                                .find(|k| k.0 == m.channel_id)
                                .map(|k| &k.1)
                        })
                        .map(|c| c.topic.clone());
                    let Some(topic) = topic else {
                        return damaged(format!(
                            "message {} (record {i} of the chunk) is on unknown channel {}",
                            m.sequence, m.channel_id
                        ));
                    };
                    let value: Value = match serde_json::from_slice(&data) {
                        Ok(v) => v,
                        Err(e) => {
                            return damaged(format!(
                                "message {} on {topic} is not JSON: {e}",
                                m.sequence
                            ));
                        }
                    };
                    let typed = match topic.as_str() {
                        "/model" => typed(&topic, &value).map(|f| content.fits.push(f)),
                        "/metrics" => typed(&topic, &value).map(|e| content.metrics.push(e)),
                        _ => Ok(()),
                    };
                    if let Err(e) = typed {
                        return damaged(format!("message {}: {e}", m.sequence));
                    }
                    first_time = first_time.min(m.log_time);
                    last_time = last_time.max(m.log_time);
                    content
                        .messages
                        .push((topic, m.log_time as f64 * 1e-9, value));
                }
                other => {
                    return damaged(format!(
                        "record {i} of the chunk is a {} record",
                        record_name(other.opcode())
                    ));
                }
            }
        }
        // The header's time range is outside the CRC: it must match the messages it covers.
        if !content.messages.is_empty()
            && (header.message_start_time, header.message_end_time) != (first_time, last_time)
        {
            return damaged(format!(
                "the chunk header's time range {}..{} ns is not its messages' {first_time}..\
                 {last_time} ns",
                header.message_start_time, header.message_end_time
            ));
        }
        // `/model` and `/metrics` pair up by episode in file order.
        let fits = self.fits.iter().chain(&content.fits);
        let metrics = self.metrics.iter().chain(&content.metrics);
        if let Some((f, m)) = fits.zip(metrics).find(|(f, m)| f.episode != m.episode) {
            return damaged(format!(
                "/model of episode {} is paired with /metrics of episode {}",
                f.episode, m.episode
            ));
        }
        Ok(Ok(content))
    }

    fn accept(&mut self, content: Content) {
        self.schemas.extend(content.schemas);
        self.channels.extend(content.channels);
        for (topic, time, value) in content.messages {
            self.messages.entry(topic).or_default().push((time, value));
        }
        self.fits.extend(content.fits);
        self.metrics.extend(content.metrics);
        self.chunks += 1;
    }

    fn finish(self, truncated: Option<Truncation>) -> Result<RunLog> {
        let path = self.path;
        let header = self
            .messages
            .get("/run/config")
            .and_then(|m| m.first())
            .map(|(_, v)| v.clone())
            .ok_or_else(|| {
                log_error(
                    path,
                    LogProblem::Corrupt,
                    "no /run/config message: not an rfx run log",
                )
            })?;
        check_version(path, header["schema_version"].as_u64())?;
        // Pairs were checked chunk by chunk; an unpaired last `/model` is an incomplete episode.
        let episodes = self
            .metrics
            .into_iter()
            .zip(self.fits)
            .map(|(m, fit)| m.join(fit))
            .collect();
        let end = self
            .messages
            .get("/run/end")
            .and_then(|m| m.last())
            .map(|(_, v)| match v["status"].as_str() {
                Some("completed") => RunEnd::Completed,
                _ => RunEnd::Failed(v["error"].as_str().unwrap_or("unknown").to_string()),
            });
        let topic_schema: BTreeMap<&str, &str> = self
            .channels
            .values()
            .map(|c| {
                let name = self.schemas.get(&c.schema_id).map_or("", |s| s.0.as_str());
                (c.topic.as_str(), name)
            })
            .collect();
        let channels = self
            .messages
            .iter()
            .map(|(topic, m)| ChannelStats {
                topic: topic.clone(),
                schema: topic_schema
                    .get(topic.as_str())
                    .map_or("", |s| s)
                    .to_string(),
                messages: m.len(),
                first_time: m.first().map_or(0.0, |x| x.0),
                last_time: m.last().map_or(0.0, |x| x.0),
            })
            .collect();
        Ok(RunLog {
            path: path.to_path_buf(),
            header,
            episodes,
            channels,
            end,
            truncated,
            messages: self.messages,
        })
    }
}

/// The opcode and length at the start of `bytes`, if they are all there.
fn frame(bytes: &[u8]) -> Option<(u8, u64)> {
    let (&opcode, rest) = bytes.split_first()?;
    let length: [u8; 8] = rest.get(..8)?.try_into().ok()?;
    Some((opcode, u64::from_le_bytes(length)))
}

fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

/// A record outside the chunks must use exactly its stated length.
fn exact(what: &str, length: usize, used: Option<usize>) -> std::result::Result<(), Cause> {
    match used {
        Some(n) if n == length => Ok(()),
        _ => Err(Cause::Damaged(format!(
            "the {what} record's {length} bytes do not parse as one"
        ))),
    }
}

fn header(body: &[u8]) -> std::result::Result<(), Cause> {
    let used = match mcap::parse_record(op::HEADER, body) {
        Ok(Record::Header(h)) => Some(8 + h.profile.len() + h.library.len()),
        _ => None,
    };
    exact("header", body.len(), used)
}

fn message_index(body: &[u8]) -> std::result::Result<(), Cause> {
    let used = match mcap::parse_record(op::MESSAGE_INDEX, body) {
        Ok(Record::MessageIndex(m)) => Some(6 + 16 * m.records.len()),
        _ => None,
    };
    exact("message index", body.len(), used)
}

fn data_end(body: &[u8]) -> std::result::Result<(), Cause> {
    let used = match mcap::parse_record(op::DATA_END, body) {
        Ok(Record::DataEnd(d)) if d.data_section_crc != 0 => Some(4),
        _ => None,
    };
    exact("data end", body.len(), used)
}

/// Feeds `bytes` (whole records) to mcap's linear reader with `options`, handing each record
/// it yields to `each`; stops at the first error.
fn scan(
    mut bytes: &[u8],
    options: LinearReaderOptions,
    mut each: impl FnMut(u8, &[u8]) -> mcap::McapResult<()>,
) -> mcap::McapResult<()> {
    let mut reader = LinearReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(bytes.len());
                reader.insert(n).copy_from_slice(&bytes[..n]);
                reader.notify_read(n);
                bytes = &bytes[n..];
            }
            LinearReadEvent::Record { data, opcode } => each(opcode, data)?,
        }
    }
    Ok(())
}

/// Checks a finished file's data-section and summary CRCs (both written by rfx, so both must
/// be there), its summary's framing, its footer and its end magic.
fn whole_file_crcs(bytes: &[u8]) -> std::result::Result<(), String> {
    let footer_at = bytes.len().checked_sub(mcap::MAGIC.len() + FRAME + 20);
    let footer = footer_at
        .and_then(|at| bytes.get(at..))
        .and_then(|r| match frame(r) {
            Some((op::FOOTER, 20)) => mcap::parse_record(op::FOOTER, &r[FRAME..FRAME + 20]).ok(),
            _ => None,
        });
    match footer {
        Some(Record::Footer(f)) if f.summary_crc != 0 => {}
        _ => return Err("no footer with a summary CRC before the end magic".into()),
    }
    let options = LinearReaderOptions::default()
        .with_emit_chunks(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        .with_record_length_limit(RECORD_LIMIT);
    scan(bytes, options, |_, _| Ok(())).map_err(|e| e.to_string())
}

fn check_version(path: &Path, version: Option<u64>) -> Result<()> {
    match version {
        Some(v) if v <= u64::from(SCHEMA_VERSION) => Ok(()),
        Some(v) => Err(log_error(
            path,
            LogProblem::NewerSchema,
            format!(
                "written with log schema version {v}; this rfx reads up to {SCHEMA_VERSION}: \
                 upgrade rfx"
            ),
        )),
        None => Err(log_error(
            path,
            LogProblem::Corrupt,
            "no log schema version",
        )),
    }
}

/// The message `value` of `topic` as its type.
fn typed<M: DeserializeOwned>(topic: &str, value: &Value) -> std::result::Result<M, String> {
    M::deserialize(value).map_err(|e| format!("not a valid {topic} message: {e}"))
}
