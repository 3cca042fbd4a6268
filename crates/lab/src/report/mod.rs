//! Reports of exploration runs: tables for people, CSV and JSON for programs.

mod csv;
mod table;
mod timing;

pub use self::csv::{RunView, csv, csv_rows, csv_text, task_names};
pub use table::{episode_line, episode_table, summary, table};
pub use timing::{timing_line, timing_table};

use crate::error::{Error, Result};
use crate::output::{Format, OutputFile};
use crate::run_result::RunResult;

/// The runs as JSON: an array of `{env, config, seconds, before_any_data, episodes}`, where
/// `before_any_data` holds `{set, max_sigma, mean_sigma}` of the model before any data.
pub fn json(results: &[RunResult]) -> Result<String> {
    let runs: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let before: Vec<serde_json::Value> = r
                .before_any_data
                .iter()
                .map(|(set, max, mean)| {
                    serde_json::json!({"set": set, "max_sigma": max, "mean_sigma": mean})
                })
                .collect();
            serde_json::json!({
                "env": r.env,
                "config": r.config,
                "seconds": r.seconds,
                "before_any_data": before,
                "episodes": r.episodes,
            })
        })
        .collect();
    serde_json::to_string_pretty(&runs).map_err(|e| Error::Config(format!("json: {e}")))
}

/// Writes the results to `out` as JSON or CSV, as its extension says.
pub fn write(out: &OutputFile, results: &[RunResult]) -> Result<()> {
    let text = match out.format() {
        Format::Json => json(results)?,
        Format::Csv => csv(results)?,
    };
    out.write(&text)
}

/// A table as Markdown: a header row of `columns` and one row per `(label, values)`.
pub fn markdown_table(
    corner: &str,
    columns: &[String],
    rows: &[(String, Vec<f64>)],
    digits: usize,
) -> String {
    let mut s = format!("| {corner} | {} |\n|---|", columns.join(" | "));
    s.push_str(&"---|".repeat(columns.len()));
    s.push('\n');
    for (label, values) in rows {
        let cells: Vec<String> = values.iter().map(|v| format!("{v:.digits$}")).collect();
        s.push_str(&format!("| {label} | {} |\n", cells.join(" | ")));
    }
    s
}
