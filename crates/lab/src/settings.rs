//! Settings: one merge of layers (a TOML file, CLI flags, Python keyword arguments) over a
//! typed base, with the same rules whatever the layer's origin.
//!
//! A layer is a tree of keys. Tables merge key by key; any other value (numbers, strings,
//! arrays) replaces the base's. After the merge the tree is read back as the typed settings,
//! and every key a layer set must survive the round trip: a key the settings do not have
//! (a typo such as `[mpc.safety.filtr]`, which serde alone would skip) is an error naming it
//! and the valid keys beside it. A value of the wrong type or out of range is an error naming
//! the layer that set it, its path, the value and what is valid; a wrong type is
//! [`Error::ConfigType`] (Python's `TypeError`), anything else [`Error::Config`].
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
use serde_path_to_error::Segment;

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

    /// Removes the top-level key `key` and returns its value, if the layer sets it.
    pub fn take(&mut self, key: &str) -> Option<Value> {
        self.value.remove(key)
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
        let mut value = Map::new();
        for (k, v) in table {
            let v = toml_to_json(&source, &k, v)?;
            value.insert(k, v);
        }
        Ok(Layer { source, value })
    }

    /// Where it came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Its keys.
    pub fn into_value(self) -> Map<String, Value> {
        self.value
    }

    /// A layer from a TOML file; a file that cannot be read is [`Error::ConfigFile`], naming it.
    pub fn toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::ConfigFile {
            path: path.to_path_buf(),
            source,
        })?;
        Layer::toml(path.display().to_string(), &text)
    }
}

/// A TOML value at `path` as JSON. TOML has `nan` and `inf`, which JSON (and so serde_json's
/// `to_value`, which would turn them into `null`) has not, and no setting accepts: they are
/// refused here, by path.
fn toml_to_json(source: &str, path: &str, value: toml::Value) -> Result<Value> {
    Ok(match value {
        toml::Value::String(s) => Value::String(s),
        toml::Value::Integer(i) => Value::from(i),
        toml::Value::Float(f) => match serde_json::Number::from_f64(f) {
            Some(n) => Value::Number(n),
            None => {
                return Err(Error::Config(format!(
                    "{source}: `{path}` = {f}: expected a finite number"
                )));
            }
        },
        toml::Value::Boolean(b) => Value::Bool(b),
        // No setting is a date: as text, it gets the usual type error naming what is valid.
        toml::Value::Datetime(d) => Value::String(d.to_string()),
        toml::Value::Array(a) => Value::Array(
            a.into_iter()
                .enumerate()
                .map(|(i, v)| toml_to_json(source, &format!("{path}[{i}]"), v))
                .collect::<Result<_>>()?,
        ),
        toml::Value::Table(t) => Value::Object(
            t.into_iter()
                .map(|(k, v)| {
                    let v = toml_to_json(source, &format!("{path}.{k}"), v)?;
                    Ok((k, v))
                })
                .collect::<Result<_>>()?,
        ),
    })
}

/// `layers`, in order, merged over `base` and read back as `T`.
pub fn merge<T, I>(base: &T, layers: I) -> Result<T>
where
    T: Serialize + DeserializeOwned,
    I: IntoIterator<Item = Layer>,
{
    let mut tree = to_tree(base)?;
    let layers: Vec<Layer> = layers.into_iter().collect();
    let mut merged = None;
    // Each layer is read back before the next: a layer that switches a tagged enum's
    // variant leaves the old variant's fields in the tree, and reading back drops them, so
    // a later layer is checked against the settings as they then stand.
    for (i, layer) in layers.iter().enumerate() {
        merge_into(&mut tree, &layer.value);
        let whole = Value::Object(tree);
        let read: T = serde_path_to_error::deserialize(&whole)
            .map_err(|e| read_back_error(&whole, &layers[..=i], e))?;
        // Serde skips keys it does not know: every key the layer set must come back.
        tree = to_tree(&read)?;
        let mut unknown = Vec::new();
        unknown_keys(&layer.value, &tree, "", &mut unknown);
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
        merged = Some(read);
    }
    match merged {
        Some(merged) => Ok(merged),
        None => {
            let whole = Value::Object(tree);
            serde_path_to_error::deserialize(&whole).map_err(|e| read_back_error(&whole, &[], e))
        }
    }
}

/// The error of reading the merged `tree` back: the layer that set the value, its path, the
/// value and what is valid, in words rather than Rust's types.
fn read_back_error(
    tree: &Value,
    layers: &[Layer],
    e: serde_path_to_error::Error<serde_json::Error>,
) -> Error {
    let segments: Vec<Segment> = e.path().iter().cloned().collect();
    let at = e.path().to_string();
    let source = layers
        .iter()
        .rev()
        .find(|l| sets(&l.value, &segments))
        .map_or("settings", |l| l.source.as_str());
    let value = lookup(tree, &segments).map(|v| {
        let text = v.to_string();
        match text.char_indices().nth(80) {
            Some((i, _)) => format!("{}…", &text[..i]),
            None => text,
        }
    });
    let inner = e.into_inner().to_string();
    // serde's messages: "invalid type: string \"x\", expected usize", "invalid value: …,
    // expected …"; others ("unknown variant …", a name's own message) are kept as they are.
    let wrong_type = inner.starts_with("invalid type:");
    let problem = match inner.split_once(", expected ") {
        Some((_, expected))
            if wrong_type || inner.starts_with("invalid value:") && value.is_some() =>
        {
            format!("expected {}", in_words(expected))
        }
        _ => inner,
    };
    let message = match value {
        Some(v) => format!("{source}: `{at}` = {v}: {problem}"),
        None => format!("{source}: `{at}`: {problem}"),
    };
    if wrong_type {
        Error::ConfigType(message)
    } else {
        Error::Config(message)
    }
}

/// What serde calls a type, as a user would say it.
fn in_words(expected: &str) -> String {
    let integer = |max: u64| format!("an integer in 0..={max}");
    match expected {
        "usize" | "u64" => integer(u64::MAX),
        "u32" => integer(u32::MAX.into()),
        "u16" => integer(u16::MAX.into()),
        "u8" => integer(u8::MAX.into()),
        "i64" | "isize" | "i32" => "an integer".to_string(),
        "f64" | "f32" => "a number".to_string(),
        "a boolean" => "true or false".to_string(),
        "a sequence" => "a list".to_string(),
        // serde_json's word for an enum: a name such as `strategy = "opax"`.
        "string or map" => "a name (a string)".to_string(),
        s if s.starts_with("struct ") => "a table of settings".to_string(),
        s => s.to_string(),
    }
}

/// Whether `layer` set the value at `path` (or a value above it that replaced a table).
fn sets(layer: &Map<String, Value>, path: &[Segment]) -> bool {
    let Some((Segment::Map { key }, rest)) = path.split_first() else {
        return false;
    };
    let mut here = match layer.get(key) {
        Some(v) => v,
        None => return false,
    };
    for segment in rest {
        let next = match (here, segment) {
            (Value::Object(m), Segment::Map { key }) => m.get(key),
            (Value::Array(a), Segment::Seq { index }) => a.get(*index),
            // A scalar or list where the path goes on: the layer replaced what was below.
            (Value::Object(_), _) => None,
            _ => return true,
        };
        match next {
            Some(v) => here = v,
            None => return false,
        }
    }
    true
}

/// The value at `path` in `tree`, if there is one.
fn lookup<'a>(tree: &'a Value, path: &[Segment]) -> Option<&'a Value> {
    path.iter()
        .try_fold(tree, |here, segment| match (here, segment) {
            (Value::Object(m), Segment::Map { key }) => m.get(key),
            (Value::Array(a), Segment::Seq { index }) => a.get(*index),
            _ => None,
        })
}

/// Explorer settings: `layers` merged over `base`, checked (once: a run takes them as they are).
pub fn explorer(
    base: &rfx_core::explore::ExplorerConfig,
    layers: impl IntoIterator<Item = Layer>,
) -> Result<rfx_core::explore::CheckedExplorerConfig> {
    let config: rfx_core::explore::ExplorerConfig = merge(base, layers)?;
    Ok(config.check()?)
}

/// Explorer settings from the TOML file at `path` over `base`, checked.
pub fn explorer_file(
    path: &Path,
    base: rfx_core::explore::ExplorerConfig,
) -> Result<rfx_core::explore::CheckedExplorerConfig> {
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
    fn a_bad_value_names_its_layer_path_value_and_what_is_valid() -> Result<()> {
        let base = ExplorerConfig::default();
        let read = |layers: Vec<Layer>| match merge(&base, layers) {
            Err(e @ (Error::Config(_) | Error::ConfigType(_))) => {
                let wrong_type = matches!(e, Error::ConfigType(_));
                (e.to_string(), wrong_type)
            }
            other => panic!("expected a settings error, got {other:?}"),
        };
        // The layer that set the value is named, not "a.toml + flags"; the range is in words,
        // not serde's "expected usize".
        let file = Layer::toml("a.toml", "episodes = \"ten\"\n")?;
        let flags = Layer::json("flags", serde_json::json!({"seed": 3}))?;
        let (e, wrong_type) = read(vec![file, flags]);
        assert_eq!(
            e,
            "config: a.toml: `episodes` = \"ten\": expected an integer in 0..=18446744073709551615"
        );
        assert!(wrong_type);
        let (e, wrong_type) = read(vec![Layer::toml("b.toml", "episodes = -3\n")?]);
        assert!(
            e.contains("b.toml: `episodes` = -3: expected an integer in 0..="),
            "{e}"
        );
        assert!(!wrong_type, "-3 is a number of the right kind out of range");
        let (e, wrong_type) = read(vec![Layer::toml("c.toml", "episodes = 2.5\n")?]);
        assert!(e.contains("`episodes` = 2.5: expected an integer"), "{e}");
        assert!(wrong_type);
        let (e, _) = read(vec![
            Layer::toml("d.toml", "[mpc]\nbeta = 1.0\n")?,
            Layer::json(
                "kwargs",
                serde_json::json!({"mpc": {"icem": {"horizon": true}}}),
            )?,
        ]);
        assert!(
            e.contains("kwargs: `mpc.icem.horizon` = true: expected an integer"),
            "{e}"
        );
        let (e, _) = read(vec![Layer::toml("e.toml", "mpc = 3\n")?]);
        assert!(e.contains("`mpc` = 3: expected a table of settings"), "{e}");
        let (e, _) = read(vec![Layer::toml(
            "f.toml",
            "[calibration]\nlevels = [0.5, \"x\"]\n",
        )?]);
        assert!(
            e.contains("`calibration.levels[1]` = \"x\": expected a number"),
            "{e}"
        );
        Ok(())
    }

    #[test]
    fn toml_nan_and_inf_are_refused_by_path() {
        // serde_json turned them into null: "invalid type: null, expected f64".
        for v in ["nan", "inf", "-inf", "+nan"] {
            let text = format!("[mpc.icem]\ninitial_std = {v}\n");
            let e = Layer::toml("g.toml", &text).err().map(|e| e.to_string());
            let e = e.unwrap_or_default();
            assert!(e.contains("g.toml: `mpc.icem.initial_std` = "), "{e}");
            assert!(e.ends_with("expected a finite number"), "{e}");
        }
        let e = Layer::toml("h.toml", "levels = [0.1, nan]\n")
            .err()
            .map(|e| e.to_string());
        assert!(e.unwrap_or_default().contains("`levels[1]` = NaN"));
    }

    #[test]
    fn a_missing_settings_file_is_named_as_one() {
        let path = Path::new("no/such/settings.toml");
        let e = Layer::toml_file(path).err();
        assert!(matches!(e, Some(Error::ConfigFile { .. })), "{e:?}");
        let e = e.map(|e| e.to_string()).unwrap_or_default();
        assert!(e.starts_with("config file no/such/settings.toml: "), "{e}");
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
