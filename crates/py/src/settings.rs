//! Settings from Python, through the application layer's one merge
//! ([`rfx_lab::settings`]): the same rules as TOML files and CLI flags.

use std::path::Path;

use pyo3::prelude::*;
use rfx_lab::settings::{Layer, merge};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::errors;

/// `over` (JSON text of an object) merged over `base`, then read back as `T`; an unknown key
/// is an error naming the valid ones.
pub fn merged<T: Serialize + DeserializeOwned>(what: &str, base: &T, over: &str) -> PyResult<T> {
    let layer = Layer::json_text(what, over).map_err(errors::lab)?;
    merge(base, [layer]).map_err(errors::lab)
}

/// Settings layers as Python hands them over, in order: `(source, format, text)` with format
/// `json` (the text is a JSON object) or `toml-file` (the text is a path).
pub fn layers(specs: Vec<(String, String, String)>) -> PyResult<Vec<Layer>> {
    specs
        .into_iter()
        .map(|(source, format, text)| match format.as_str() {
            "json" => Layer::json_text(source, &text),
            "toml-file" => Layer::toml_file(Path::new(&text)),
            other => Err(rfx_lab::Error::Config(format!(
                "{source}: unknown settings format '{other}'; valid choices: json, toml-file"
            ))),
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(errors::lab)
}

/// `value` as JSON text, for Python to read back as a dict.
pub fn to_json<T: Serialize>(what: &str, value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| errors::config(what, e))
}
