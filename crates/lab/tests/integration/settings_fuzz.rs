//! Property tests of the settings parser: random TOML text, random bytes, and
//! mutations of the presets' TOML fed to `rfx_lab::settings`. Whatever the input, nothing
//! panics; the result is settings that validate, or a typed error whose message names what
//! was wrong (for an unknown key, the key) in words rather than Rust's types.
//!
//! Cases: 800 random TOML documents, 600 random byte strings (as TOML and as JSON), 2000
//! mutated presets and 400 presets with an unknown key: 3800 in all, a few seconds.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rfx_core::explore::{CheckedExplorerConfig, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy as Explore;
use rfx_lab::Error;
use rfx_lab::settings::{Layer, explorer, to_toml};
use rfx_sim::EnvKind;

use crate::common::proptest_config;

/// Every preset (each system, strategy and model family) as the TOML `--print-config` shows.
fn preset_texts() -> Vec<String> {
    let mut out = Vec::new();
    for env in EnvKind::ALL {
        for strategy in Explore::ALL {
            for model in ModelKind::ALL {
                let c = rfx_lab::preset::preset(env, strategy, model, 3, 1);
                out.push(to_toml(&c).expect("a preset prints"));
            }
        }
    }
    out
}

/// The property every outcome must have.
fn check(result: rfx_lab::Result<CheckedExplorerConfig>) -> Result<(), TestCaseError> {
    let e = match result {
        Ok(c) => {
            prop_assert!(c.validate().is_ok(), "merged settings that do not validate");
            return Ok(());
        }
        Err(e) => e,
    };
    let message = e.to_string();
    match &e {
        Error::Config(m) | Error::ConfigType(m) => prop_assert!(!m.trim().is_empty()),
        Error::Core(rfx_core::Error::InvalidOption { name, expected, .. }) => {
            prop_assert!(!name.is_empty() && !expected.is_empty(), "{message}");
            prop_assert!(!expected.contains("docs"), "{message}");
        }
        Error::Core(rfx_core::Error::UnknownName { valid, .. }) => {
            prop_assert!(!valid.is_empty(), "{message}")
        }
        // A size too big for this machine, named with the memory it would need.
        Error::Core(rfx_core::Error::Memory { setting, .. }) => {
            prop_assert!(
                !setting.is_empty() && message.contains("memory"),
                "{message}"
            )
        }
        other => prop_assert!(false, "an untyped settings error: {other:?}"),
    }
    // What is valid in words: no Rust type names.
    for jargon in ["usize", "u64", "f64", "struct "] {
        prop_assert!(!message.contains(jargon), "{jargon} in {message}");
    }
    Ok(())
}

/// `text` as a TOML layer merged over the pendulum preset, checked.
fn check_toml(text: &str) -> Result<(), TestCaseError> {
    let base = rfx_lab::preset::preset(EnvKind::Pendulum, Explore::Opax, ModelKind::Ensemble, 3, 0);
    match Layer::toml("fuzz.toml", text) {
        Ok(layer) => check(explorer(&base, [layer])),
        Err(e) => check(Err(e)),
    }
}

/// Keys from the settings (valid in some table) and a few that are in none.
const KEYS: &[&str] = &[
    "episodes",
    "steps",
    "strategy",
    "seed",
    "holdout_every",
    "zero_shot_every",
    "exploration_task",
    "model",
    "kind",
    "ensemble",
    "members",
    "hidden",
    "learning_rate",
    "weight_decay",
    "mpc",
    "icem",
    "horizon",
    "population",
    "elites",
    "keep_elites",
    "initial_std",
    "momentum",
    "beta",
    "safety",
    "constraints",
    "filter",
    "calibration",
    "levels",
    "method",
    "gp",
    "sparse_gp",
    "inducing_points",
    "zero_shot_mpc",
    "bogus",
    "épisodes",
    "",
];

/// A TOML value of a random type, written as text.
fn value_text() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|i| i.to_string()),
        (0u64..40).prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|f| format!("{f:?}")),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        any::<bool>().prop_map(|b| b.to_string()),
        prop::sample::select(KEYS).prop_map(|k| format!("\"{k}\"")),
        Just("\"opax\"".to_string()),
        Just("[]".to_string()),
        prop::collection::vec(0u32..300, 0..4).prop_map(|v| format!("{v:?}")),
        Just("{ a = 1 }".to_string()),
        Just("1979-05-27T07:32:00Z".to_string()),
        Just("\"unterminated".to_string()),
    ]
}

/// A dotted key path of settings keys.
fn key_path() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(KEYS), 1..4).prop_map(|k| {
        k.iter()
            .map(|k| {
                if k.is_empty() || !k.is_ascii() {
                    format!("\"{k}\"")
                } else {
                    k.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(".")
    })
}

/// A random TOML document: assignments, tables, arrays of tables and the odd garbage line.
fn toml_text() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        4 => (key_path(), value_text()).prop_map(|(k, v)| format!("{k} = {v}")),
        1 => key_path().prop_map(|k| format!("[{k}]")),
        1 => key_path().prop_map(|k| format!("[[{k}]]")),
        1 => prop::collection::vec(any::<char>(), 0..12).prop_map(|c| c.into_iter().collect()),
    ];
    prop::collection::vec(line, 0..12).prop_map(|lines| lines.join("\n"))
}

/// One edit of a preset's text.
#[derive(Debug, Clone)]
enum Mutation {
    /// Remove `len` characters at `at`.
    Delete { at: usize, len: usize },
    /// Repeat the line at `at`.
    DuplicateLine { at: usize },
    /// Replace the character at `at`.
    Flip { at: usize, to: char },
    /// Give the assignment on line `at` a value of a random type.
    Retype { at: usize, value: String },
    /// Insert `key = value` after line `at`.
    Insert {
        at: usize,
        key: String,
        value: String,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => (any::<usize>(), 1usize..6).prop_map(|(at, len)| Mutation::Delete { at, len }),
        1 => any::<usize>().prop_map(|at| Mutation::DuplicateLine { at }),
        1 => (any::<usize>(), any::<char>()).prop_map(|(at, to)| Mutation::Flip { at, to }),
        6 => (any::<usize>(), value_text()).prop_map(|(at, value)| Mutation::Retype { at, value }),
        2 => (any::<usize>(), key_path(), value_text())
            .prop_map(|(at, key, value)| Mutation::Insert { at, key, value }),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    match m {
        Mutation::Delete { at, len } => {
            let at = at % chars.len().max(1);
            let end = (at + len).min(chars.len());
            chars[..at].iter().chain(&chars[end..]).collect()
        }
        Mutation::Flip { at, to } => {
            let mut chars = chars;
            if !chars.is_empty() {
                let at = at % chars.len();
                chars[at] = *to;
            }
            chars.into_iter().collect()
        }
        Mutation::DuplicateLine { at } => {
            if !lines.is_empty() {
                let at = at % lines.len();
                lines.insert(at, lines[at].clone());
            }
            lines.join("\n")
        }
        Mutation::Retype { at, value } => {
            if !lines.is_empty() {
                let at = at % lines.len();
                if let Some((key, _)) = lines[at].split_once(" = ") {
                    lines[at] = format!("{key} = {value}");
                }
            }
            lines.join("\n")
        }
        Mutation::Insert { at, key, value } => {
            let at = at % (lines.len() + 1);
            lines.insert(at, format!("{key} = {value}"));
            lines.join("\n")
        }
    }
}

proptest! {
    #![proptest_config(proptest_config(800))]
    #[test]
    fn random_toml_is_settings_or_a_typed_error(text in toml_text()) {
        check_toml(&text)?;
    }
}

proptest! {
    #![proptest_config(proptest_config(600))]
    #[test]
    fn random_bytes_are_a_typed_error_or_settings(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let text = String::from_utf8_lossy(&bytes);
        check_toml(&text)?;
        let base = ExplorerConfig::default();
        match Layer::json_text("fuzz.json", &text) {
            Ok(layer) => check(explorer(&base, [layer]))?,
            Err(e) => check(Err(e))?,
        }
    }
}

proptest! {
    #![proptest_config(proptest_config(2000))]
    #[test]
    fn mutated_presets_are_settings_or_a_typed_error(
        preset in prop::sample::select(preset_texts()),
        mutations in prop::collection::vec(mutation(), 1..3),
    ) {
        let text = mutations.iter().fold(preset, |t, m| apply(&t, m));
        check_toml(&text)?;
    }
}

proptest! {
    #![proptest_config(proptest_config(400))]
    #[test]
    fn an_unknown_key_in_a_preset_is_named(
        preset in prop::sample::select(preset_texts()),
        line in any::<usize>(),
        name in prop::collection::vec(prop::sample::select(&['a', 'q', 'z', '_', '7'][..]), 1..8),
        value in value_text(),
    ) {
        // A key no table has, inserted under a random header (or at the top).
        let key = format!("zz{}", name.into_iter().collect::<String>());
        let mut lines: Vec<&str> = preset.lines().collect();
        let at = line % (lines.len() + 1);
        let assignment = format!("{key} = {value}");
        lines.insert(at, &assignment);
        let text = lines.join("\n");
        let base = ExplorerConfig::default();
        let result = Layer::toml("fuzz.toml", &text).and_then(|l| explorer(&base, [l]));
        match result {
            // An array of tables' header above it (`[[mpc.safety.constraints]]`) can put the
            // key where the value's own type error is met first; any other outcome names it.
            Err(Error::Config(m)) if m.contains("unknown setting") => {
                prop_assert!(m.contains(&key), "{m}");
            }
            Err(Error::Config(m)) | Err(Error::ConfigType(m)) => {
                // A bad value (TOML syntax, NaN) is reported before the key is looked up.
                prop_assert!(!m.is_empty());
            }
            other => prop_assert!(false, "{key} was not refused: {other:?}"),
        }
    }
}
