//! Settings: one merge of layers (a TOML file, CLI flags, Python keyword arguments) over a
//! typed base, with the same rules whatever the layer's origin.
//!
//! A layer is a tree of keys. Tables merge key by key; any other value (numbers, strings,
//! arrays) replaces the base's. After the merge the tree is read back as the typed settings,
//! and every key a layer set must survive the round trip: a key the settings do not have
//! (a typo such as `[mpc.safety.filtr]`, which serde alone would skip) is an error naming it
//! and the valid keys beside it.
//!
//! ```
//! use rfx_lab::settings::{Layer, merge};
//! use rfx_core::explore::ExplorerConfig;
//!
//! let base = ExplorerConfig::default();
//! let file = Layer::toml("run.toml", "episodes = 3\n[mpc.icem]\nhorizon = 12\n")?;
//! let flags = Layer::json("flags", serde_json::json!({"seed": 7}))?;
//! let c = merge(&base, [file, flags])?;
//! assert_eq!((c.episodes, c.mpc.icem.horizon, c.seed), (3, 12, 7));
//!
//! let typo = Layer::toml("run.toml", "[mpc.icem]\nhorizn = 12\n")?;
//! let e = merge(&base, [typo]).unwrap_err().to_string();
//! assert!(e.contains("mpc.icem.horizn") && e.contains("horizon"), "{e}");
//! # Ok::<(), rfx_lab::Error>(())
//! ```

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::error::{Error, Result};

/// One source of settings: where it came from (for messages) and its keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    source: String,
    value: Map<String, Value>,
}

impl Layer {
    /// A layer of keys (CLI flags, say).
    pub fn new(source: impl Into<String>, value: Map<String, Value>) -> Self {
        Layer {
            source: source.into(),
            value,
        }
    }

    /// A layer from JSON-like data (Python keyword arguments, say): it must be an object.
    pub fn json(source: impl Into<String>, value: Value) -> Result<Self> {
        let source = source.into();
        match value {
            Value::Object(value) => Ok(Layer { source, value }),
            other => Err(Error::Config(format!(
                "{source}: expected a table of settings, got {other}"
            ))),
        }
    }

    /// A layer from JSON text.
    pub fn json_text(source: impl Into<String>, text: &str) -> Result<Self> {
        let source = source.into();
        let value: Value = serde_json::from_str(text)
            .map_err(|e| Error::Config(format!("{source}: not a JSON object: {e}")))?;
        Layer::json(source, value)
    }

    /// A layer from TOML text.
    pub fn toml(source: impl Into<String>, text: &str) -> Result<Self> {
        let source = source.into();
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| Error::Config(format!("{source}: {e}")))?;
        let value =
            serde_json::to_value(table).map_err(|e| Error::Config(format!("{source}: {e}")))?;
        Layer::json(source, value)
    }

    /// A layer from a TOML file.
    pub fn toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        Layer::toml(path.display().to_string(), &text)
    }
}

/// `layers`, in order, merged over `base` and read back as `T`.
pub fn merge<T, I>(base: &T, layers: I) -> Result<T>
where
    T: Serialize + DeserializeOwned,
    I: IntoIterator<Item = Layer>,
{
    let mut tree = to_tree(base)?;
    let layers: Vec<Layer> = layers.into_iter().collect();
    for layer in &layers {
        merge_into(&mut tree, &layer.value);
    }
    let sources: Vec<&str> = layers.iter().map(|l| l.source.as_str()).collect();
    let merged: T = serde_path_to_error::deserialize(Value::Object(tree)).map_err(|e| {
        let at = e.path().to_string();
        let source = sources.join(" + ");
        let source = if source.is_empty() {
            "settings"
        } else {
            &source
        };
        Error::Config(format!("{source}: `{at}`: {}", e.into_inner()))
    })?;
    // Serde skips keys it does not know: every key a layer set must come back.
    let known = to_tree(&merged)?;
    for layer in &layers {
        let mut unknown = Vec::new();
        unknown_keys(&layer.value, &known, "", &mut unknown);
        if let Some((first, valid)) = unknown.first() {
            let paths: Vec<&str> = unknown.iter().map(|u| u.0.as_str()).collect();
            return Err(Error::Config(format!(
                "{}: unknown setting{} {}; valid beside {first}: {}",
                layer.source,
                if paths.len() == 1 { "" } else { "s" },
                paths.join(", "),
                if valid.is_empty() {
                    "none".to_string()
                } else {
                    valid.join(", ")
                }
            )));
        }
    }
    Ok(merged)
}

/// Explorer settings: `layers` merged over `base`, validated.
pub fn explorer(
    base: &rfx_core::explore::ExplorerConfig,
    layers: impl IntoIterator<Item = Layer>,
) -> Result<rfx_core::explore::ExplorerConfig> {
    let config: rfx_core::explore::ExplorerConfig = merge(base, layers)?;
    config.validate()?;
    Ok(config)
}

/// Explorer settings from the TOML file at `path` over `base`, validated.
pub fn explorer_file(
    path: &Path,
    base: rfx_core::explore::ExplorerConfig,
) -> Result<rfx_core::explore::ExplorerConfig> {
    explorer(&base, [Layer::toml_file(path)?])
}

/// `value` as a tree of settings.
pub fn to_tree<T: Serialize>(value: &T) -> Result<Map<String, Value>> {
    match serde_json::to_value(value).map_err(|e| Error::Config(e.to_string()))? {
        Value::Object(m) => Ok(m),
        other => Err(Error::Config(format!(
            "settings must be a table, not {other}"
        ))),
    }
}

/// The settings as TOML, the format `--config` reads.
pub fn to_toml<T: Serialize>(value: &T) -> Result<String> {
    toml::to_string(value).map_err(|e| Error::Config(e.to_string()))
}

fn merge_into(base: &mut Map<String, Value>, over: &Map<String, Value>) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(Value::Object(b)), Value::Object(o)) => merge_into(b, o),
            (_, v) => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The dotted paths of `set`'s keys that `known` lacks, each with the valid keys beside it.
fn unknown_keys(
    set: &Map<String, Value>,
    known: &Map<String, Value>,
    prefix: &str,
    out: &mut Vec<(String, Vec<String>)>,
) {
    for (k, v) in set {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (v, known.get(k)) {
            (_, None) => {
                let mut valid: Vec<String> = known.keys().cloned().collect();
                valid.sort_unstable();
                out.push((path, valid));
            }
            (Value::Object(s), Some(Value::Object(n))) => unknown_keys(s, n, &path, out),
            (Value::Array(s), Some(Value::Array(n))) => {
                for (i, (s, n)) in s.iter().zip(n).enumerate() {
                    if let (Value::Object(s), Value::Object(n)) = (s, n) {
                        unknown_keys(s, n, &format!("{path}[{i}]"), out);
                    }
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rfx_core::explore::ExplorerConfig;

    #[test]
    fn layers_apply_in_order_and_tables_merge() -> Result<()> {
        let base = ExplorerConfig::default();
        let a = Layer::toml("a", "episodes = 3\nseed = 1\n[mpc.icem]\nhorizon = 9\n")?;
        let b = Layer::json(
            "b",
            serde_json::json!({"seed": 2, "mpc": {"icem": {"elites": 4}}}),
        )?;
        let c = merge(&base, [a, b])?;
        assert_eq!((c.episodes, c.seed), (3, 2));
        assert_eq!((c.mpc.icem.horizon, c.mpc.icem.elites), (9, 4));
        assert_eq!(c.mpc.icem.population, base.mpc.icem.population);
        Ok(())
    }

    #[test]
    fn unknown_keys_are_named_with_the_valid_ones() -> Result<()> {
        let base = ExplorerConfig::default();
        let e = merge(
            &base,
            [Layer::json("kwargs", serde_json::json!({"episods": 3}))?],
        )
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(e.contains("kwargs: unknown setting episods;"), "{e}");
        assert!(
            e.contains("episodes") && e.contains("zero_shot_every"),
            "{e}"
        );
        // Below an option that is off in the base (`mpc.safety` is None) a typo is caught
        // by the round trip.
        let text = "[mpc.safety]\nconstraints = []\nmargn = 1.0\n";
        let e = merge(&base, [Layer::toml("f.toml", text)?])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("mpc.safety.margn"), "{e}");
        Ok(())
    }

    #[test]
    fn wrong_types_name_the_key() -> Result<()> {
        let base = ExplorerConfig::default();
        let layer = Layer::json(
            "kwargs",
            serde_json::json!({"mpc": {"icem": {"horizon": "x"}}}),
        )?;
        let e = merge(&base, [layer])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("mpc.icem.horizon"), "{e}");
        Ok(())
    }

    #[test]
    fn a_layer_must_be_a_table() {
        assert!(Layer::json_text("kwargs", "[1, 2]").is_err());
        assert!(Layer::json("x", serde_json::json!(3)).is_err());
        assert!(Layer::toml("f.toml", "episodes = ").is_err());
    }

    #[test]
    fn the_merge_of_nothing_is_the_base() -> Result<()> {
        let base = ExplorerConfig::default();
        assert_eq!(merge(&base, [])?, base);
        let round = Layer::toml("print", &to_toml(&base)?)?;
        assert_eq!(merge(&ExplorerConfig::default(), [round])?, base);
        Ok(())
    }
}
