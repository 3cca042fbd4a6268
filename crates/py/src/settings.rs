//! Settings from Python: a JSON object merged over a typed default, unknown keys refused.

use pyo3::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::errors;

/// `over` (JSON text of an object) merged key by key over `base`, then read back as `T`.
/// A key `base` does not have is an error listing the valid ones, so a typo never passes
/// silently; where `base` holds `null` (an option that is off) any value is accepted.
pub fn merged<T: Serialize + DeserializeOwned>(what: &str, base: &T, over: &str) -> PyResult<T> {
    let mut value = serde_json::to_value(base).map_err(|e| errors::config(what, e))?;
    let over: Value = serde_json::from_str(over).map_err(|e| errors::config(what, e))?;
    merge(&mut value, over, what)?;
    serde_json::from_value(value).map_err(|e| errors::config(what, e))
}

fn merge(base: &mut Value, over: Value, path: &str) -> PyResult<()> {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                let here = format!("{path}.{k}");
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v, &here)?,
                    None => {
                        let mut valid: Vec<&str> = b.keys().map(String::as_str).collect();
                        valid.sort_unstable();
                        return Err(errors::config(
                            &here,
                            format!("unknown setting; valid: {}", valid.join(", ")),
                        ));
                    }
                }
            }
            Ok(())
        }
        (slot, v) => {
            *slot = v;
            Ok(())
        }
    }
}

/// `value` as JSON text, for Python to read back as a dict.
pub fn to_json<T: Serialize>(what: &str, value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| errors::config(what, e))
}
