//! The channels of a run log and their JSON Schemas (draft 2020-12), written into the file so
//! that any MCAP reader can decode and check the messages without rfx. Each schema is derived
//! from its channel's message type in [`message`](super::message) by
//! [`schemars::schema_for!`], so a message and its schema cannot disagree.

use schemars::schema_for;
use serde_json::Value;

use super::message::{
    AnalysisResult, ChannelMessage, EpisodeMetrics, FrameTransforms, ModelFit, Plan, RlEvaluation,
    RlIteration, RunConfig, RunEnd, SceneUpdate, SigmaMap, Transition, Uncertainty,
};

/// The version of the message layout; readers refuse files with a larger one.
pub const SCHEMA_VERSION: u32 = 1;

/// One channel: its topic, schema name and schema.
pub(crate) struct ChannelSpec {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: Value,
}

/// The channel of messages `M`.
fn channel<M: ChannelMessage>() -> ChannelSpec {
    ChannelSpec {
        topic: M::TOPIC,
        schema_name: M::SCHEMA_NAME,
        schema: schema_for!(M).to_value(),
    }
}

/// Every channel rfx writes, in the order they are registered.
pub(crate) fn channels() -> Vec<ChannelSpec> {
    vec![
        channel::<RunConfig>(),
        channel::<Transition>(),
        channel::<Uncertainty>(),
        channel::<Plan>(),
        channel::<ModelFit>(),
        channel::<EpisodeMetrics>(),
        channel::<SigmaMap>(),
        channel::<AnalysisResult>(),
        channel::<RlIteration>(),
        channel::<RlEvaluation>(),
        channel::<RunEnd>(),
        channel::<FrameTransforms>(),
        channel::<SceneUpdate>(),
    ]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use std::collections::{BTreeMap, BTreeSet};

    use serde::de::DeserializeOwned;
    use serde_json::{Value, json};

    use super::channels;
    use crate::record::message::*;

    fn stamp() -> Time {
        Time::from_nanos(1_250_000_000)
    }

    /// One message of every channel, with every list non-empty where rfx fills it.
    /// Each with its text and its text read back as a `Value`.
    fn samples() -> Vec<(&'static str, String, Value)> {
        fn sample<M: ChannelMessage + DeserializeOwned + PartialEq + std::fmt::Debug>(
            m: M,
        ) -> (&'static str, String, Value) {
            let text = serde_json::to_string(&m).unwrap();
            let back: M = serde_json::from_str(&text).unwrap();
            assert_eq!(back, m, "{} does not round-trip", M::TOPIC);
            (M::TOPIC, text.clone(), serde_json::from_str(&text).unwrap())
        }
        vec![
            sample(RunConfig {
                config: json!({"episodes": 2, "seed": 3}),
                evaluation_sets: vec!["reference".into()],
                model: "ensemble".into(),
                rfx_version: "0.1.0".into(),
                schema_version: super::SCHEMA_VERSION,
                seed: 3,
                strategy: "opax".into(),
                system: SystemInfo {
                    action_dim: 1,
                    action_high: vec![1.0],
                    action_low: vec![-1.0],
                    dt: 0.05,
                    name: "pendulum".into(),
                    observation_dim: 3,
                },
                tasks: vec!["swing-up".into()],
            }),
            sample(Transition {
                action: vec![0.5],
                episode: 0,
                next_observation: vec![1.0, 0.0, 0.1],
                observation: vec![1.0, 0.0, 0.0],
                rewards: BTreeMap::from([("swing-up".to_string(), -1.5)]),
                step: 4,
                terminated: false,
                time: 0.25,
            }),
            sample(Uncertainty {
                aleatoric_std: vec![0.01],
                episode: 1,
                epistemic_std: vec![0.2],
                information_gain: 0.3,
                predicted_delta: vec![0.1],
                prediction_error: vec![-0.02],
                step: 2,
                time: 1.5,
            }),
            sample(Plan {
                candidates: 40,
                episode: 1,
                eta: vec![0.1, -0.2],
                iterations: 2,
                seconds: 0.01,
                step: 2,
                strategy: "opax".into(),
                time: 1.5,
                value: 3.5,
            }),
            sample(ModelFit {
                alpha: vec![1.2],
                coverage: vec![0.9],
                episode: 1,
                fit_seconds: 0.5,
                holdout_size: 10,
                loss: 0.03,
                time: 3.0,
                train_size: 50,
            }),
            sample(EpisodeMetrics {
                episode: 1,
                information_gain: 4.0,
                interventions: Some(2),
                model_error: vec![crate::accuracy::SetError {
                    set: "reference".into(),
                    points: 100,
                    max: 0.5,
                    mean: 0.1,
                    per_dim: vec![0.05, 0.05],
                    coverage: vec![0.9, 0.95],
                    coverage_joint: 0.88,
                }],
                plan_seconds: 0.2,
                target_std: vec![0.5, 2.0],
                time: 3.0,
                uncertainty: vec![SetUncertainty {
                    max: 0.9,
                    mean: 0.4,
                    set: "reference".into(),
                }],
                uncertainty_normalized: vec![SetUncertainty {
                    max: 1.8,
                    mean: 0.6,
                    set: "reference".into(),
                }],
                violations: None,
                zero_shot: vec![ZeroShotReturn {
                    value: -120.0,
                    task: "swing-up".into(),
                }],
                zero_shot_seconds: 0.3,
                evaluation_seconds: 0.05,
                event_seconds: 0.02,
                episode_seconds: 1.1,
            }),
            sample(SigmaMap {
                episode: 1,
                error: Some(vec![vec![0.05, 0.5], vec![0.02, 1.5]]),
                sigma: vec![vec![0.1, 0.2], vec![0.3, 0.4]],
                time: 3.0,
                x: vec![0.0, 1.0],
                x_name: "theta".into(),
                y: vec![-1.0, 1.0],
                y_name: "omega".into(),
            }),
            sample(AnalysisResult {
                kind: "robust_model".into(),
                result: json!({"strategy": "opax", "returns": [1.0, 2.0]}),
                time: 3.0,
            }),
            sample(RlIteration {
                beta: 1.0,
                clip_fraction: 0.1,
                entropy: 0.6,
                episodes: 3,
                iteration: 2,
                kl: 0.01,
                learner: "protagonist".into(),
                loss: -0.02,
                mean_return: Some(120.0),
                regularizer: 0.003,
                steps: 4096,
                value_loss: 3.5,
            }),
            sample(RlEvaluation {
                attack: "divergence".into(),
                epsilon: 0.3,
                mean: 250.0,
                p_attack: 1.0,
                returns: vec![200.0, 300.0],
            }),
            sample(RunEnd {
                episodes: 2,
                error: Some("stopped".into()),
                status: Status::Failed,
            }),
            sample(FrameTransforms {
                transforms: vec![FrameTransform {
                    child_frame_id: "pole".into(),
                    parent_frame_id: "world".into(),
                    rotation: Quaternion::about_y(0.3),
                    timestamp: stamp(),
                    translation: Vector3::from([0.1, 0.0, 0.5]),
                }],
            }),
            sample(SceneUpdate {
                deletions: vec![],
                entities: vec![SceneEntity {
                    arrows: vec![],
                    cubes: vec![CubePrimitive {
                        color: Color {
                            a: 1.0,
                            b: 0.9,
                            g: 0.5,
                            r: 0.2,
                        },
                        pose: Pose {
                            orientation: Quaternion::about_y(0.3),
                            position: Vector3::from([0.1, 0.0, 0.5]),
                        },
                        size: Vector3::from([0.05, 0.05, 1.0]),
                    }],
                    cylinders: vec![],
                    frame_id: "world".into(),
                    frame_locked: false,
                    id: "pole".into(),
                    lifetime: Time::default(),
                    lines: vec![],
                    metadata: vec![],
                    models: vec![],
                    spheres: vec![],
                    texts: vec![],
                    timestamp: stamp(),
                    triangles: vec![],
                }],
            }),
        ]
    }

    /// Fields that may be absent when a message is read (`Option`s and `#[serde(default)]`),
    /// as paths from the message's root.
    const OPTIONAL: &[&str] = &[
        "/mean_return",
        "/system/action_high",
        "/system/action_low",
        "/interventions",
        "/evaluation_seconds",
        "/event_seconds",
        "/episode_seconds",
        "/model_error",
        "/target_std",
        "/uncertainty_normalized",
        "/violations",
        "/error",
        "/entities[]/arrows",
        "/entities[]/cylinders",
        "/entities[]/frame_locked",
        "/entities[]/lifetime",
        "/entities[]/lines",
        "/entities[]/metadata",
        "/entities[]/models",
        "/entities[]/spheres",
        "/entities[]/texts",
        "/entities[]/triangles",
    ];

    fn resolve<'a>(root: &'a Value, schema: &'a Value) -> &'a Value {
        match schema["$ref"].as_str() {
            Some(r) => {
                let name = r.strip_prefix("#/$defs/").expect("a local definition");
                &root["$defs"][name]
            }
            None => schema,
        }
    }

    fn json_type(value: &Value) -> &'static str {
        match value {
            Value::Null => "null",
            Value::Bool(_) => "boolean",
            Value::Number(n) if n.is_u64() || n.is_i64() => "integer",
            Value::Number(_) => "number",
            Value::String(_) => "string",
            Value::Array(_) => "array",
            Value::Object(_) => "object",
        }
    }

    /// Walks `value` and its schema together: types agree, an object's `properties` are its
    /// keys, and `required` is every key but the optional ones.
    fn check(root: &Value, schema: &Value, value: &Value, at: &str, seen: &mut BTreeSet<String>) {
        let schema = resolve(root, schema);
        if let Some(t) = schema.get("type") {
            let types: Vec<&str> = match t {
                Value::String(s) => vec![s.as_str()],
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                _ => panic!("{at}: bad type {t}"),
            };
            let ty = json_type(value);
            assert!(
                types.contains(&ty) || (ty == "integer" && types.contains(&"number")),
                "{at}: a {ty} against {types:?}"
            );
        }
        match value {
            Value::Object(map) => {
                let Some(properties) = schema.get("properties").and_then(Value::as_object) else {
                    // A free-form object or a map (`additionalProperties`).
                    assert_eq!(schema["type"], "object", "{at}");
                    return;
                };
                let keys: Vec<&String> = map.keys().collect();
                let props: Vec<&String> = properties.keys().collect();
                assert_eq!(props, keys, "{at}: properties and serialized keys");
                let required: BTreeSet<&str> = schema["required"]
                    .as_array()
                    .map(|r| r.iter().filter_map(Value::as_str).collect())
                    .unwrap_or_default();
                let non_optional: BTreeSet<&str> = map
                    .keys()
                    .filter(|k| !OPTIONAL.contains(&format!("{at}/{k}").as_str()))
                    .map(String::as_str)
                    .collect();
                assert_eq!(required, non_optional, "{at}: required");
                assert_eq!(schema["additionalProperties"], Value::Null, "{at}");
                for (k, v) in map {
                    let path = format!("{at}/{k}");
                    check(root, &properties[k], v, &path, seen);
                    seen.insert(path);
                }
            }
            Value::Array(items) => {
                for item in items {
                    check(root, &schema["items"], item, &format!("{at}[]"), seen);
                }
            }
            _ => {}
        }
    }

    #[test]
    fn record_every_channel_has_a_derived_schema_that_matches_its_messages() {
        let specs = channels();
        let samples = samples();
        let topics: Vec<&str> = specs.iter().map(|s| s.topic).collect();
        let sampled: Vec<&str> = samples.iter().map(|s| s.0).collect();
        assert_eq!(topics, sampled);
        let unique: BTreeSet<&str> = topics.iter().copied().collect();
        assert_eq!(unique.len(), topics.len());
        let mut seen = BTreeSet::new();
        for (spec, (_, _, message)) in specs.iter().zip(&samples) {
            let schema = &spec.schema;
            assert_eq!(
                schema["$schema"], "https://json-schema.org/draft/2020-12/schema",
                "{}",
                spec.topic
            );
            assert_eq!(schema["title"], spec.schema_name, "{}", spec.topic);
            assert_eq!(schema["type"], "object", "{}", spec.topic);
            check(schema, schema, message, "", &mut seen);
        }
        for path in OPTIONAL {
            assert!(seen.contains(*path), "{path} is in no sample");
        }
    }

    #[test]
    fn record_a_sigma_map_from_before_the_error_grid_still_decodes() {
        // A `/sigma_map` message as logs written before the error grid hold it.
        let old = r#"{"episode":2,"sigma":[[0.1,0.2]],"time":3.0,"x":[0.0,1.0],"x_name":"theta","y":[0.5],"y_name":"theta_dot"}"#;
        let m: SigmaMap = serde_json::from_str(old).unwrap();
        assert_eq!(m.error, None);
        assert_eq!(m.sigma, vec![vec![0.1, 0.2]]);
        // Its schema does not require the field, and a grid without truth writes `null`.
        let spec = channels()
            .into_iter()
            .find(|c| c.topic == SigmaMap::TOPIC)
            .unwrap();
        let required = spec.schema["required"].as_array().unwrap();
        assert!(!required.contains(&json!("error")), "{required:?}");
        assert!(required.contains(&json!("sigma")), "{required:?}");
        let text = serde_json::to_string(&m).unwrap();
        assert!(
            text.starts_with(r#"{"episode":2,"error":null,"sigma""#),
            "{text}"
        );
    }

    #[test]
    fn record_messages_serialize_with_sorted_keys() {
        // Logs written before the message types were `serde_json::Value`s, whose keys are
        // sorted: a message's text is the same as its `Value`'s when its fields are declared
        // in that order, at every level.
        for (topic, text, value) in samples() {
            assert_eq!(serde_json::to_string(&value).unwrap(), text, "{topic}");
        }
    }
}
