//! What `rfx inspect` prints of a run log.

use std::fmt::Write as _;

use crate::error::Result;
use crate::report::episode_table;

/// What `rfx inspect` prints: the run's outcome (and, for a recovered log, where reading
/// stopped and what it kept) and description, its settings as TOML, the
/// per-episode table and per-channel statistics.
pub fn inspect(log: &rfx_core::record::RunLog) -> Result<String> {
    use rfx_core::record::RunEnd;
    let mut out = String::new();
    let h = &log.header;
    let status = match (&log.end, &log.truncated) {
        (Some(RunEnd::Completed), _) => "completed".to_string(),
        (Some(RunEnd::Failed(e)), _) => format!("failed: {e}"),
        (None, Some(_)) => "unfinished; read up to the first damaged or missing record".to_string(),
        (None, None) => "unfinished; every chunk read".to_string(),
    };
    let _ = writeln!(out, "run {}: {status}", log.path.display());
    // Where recovery stopped and what it kept; nothing from that record on is shown.
    if let Some(t) = &log.truncated {
        let _ = writeln!(out, "recovery {t}");
    }
    let _ = writeln!(
        out,
        "system {} (dt {} s), strategy {}, model {}, seed {}, rfx {}, log schema {}",
        log.system(),
        h["system"]["dt"],
        h["strategy"].as_str().unwrap_or("?"),
        h["model"].as_str().unwrap_or("?"),
        h["seed"],
        h["rfx_version"].as_str().unwrap_or("?"),
        h["schema_version"]
    );
    let _ = writeln!(out, "\n[settings]");
    if crate::rl::is_rl_log(log) {
        out.push_str(&crate::rl::log_tables(log)?);
    } else {
        out.push_str(&crate::settings::to_toml(&log.config()?)?);
        let _ = writeln!(out, "\n[episodes] {} complete", log.episodes.len());
        out.push_str(&episode_table(&log.episodes));
        out.push_str(&crate::robust::results_table(log));
    }
    let _ = writeln!(out, "\n[channels]");
    let _ = writeln!(
        out,
        "{:<14} {:<26} {:>9} {:>10} {:>10}",
        "topic", "schema", "messages", "first (s)", "last (s)"
    );
    for c in &log.channels {
        let _ = writeln!(
            out,
            "{:<14} {:<26} {:>9} {:>10.2} {:>10.2}",
            c.topic, c.schema, c.messages, c.first_time, c.last_time
        );
    }
    Ok(out)
}
