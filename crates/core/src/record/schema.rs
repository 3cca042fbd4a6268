//! The channels of a run log and their JSON Schemas (draft 2020-12), written into the file so
//! that any MCAP reader can decode and check the messages without rfx.

use serde_json::{Value, json};

/// The version of the message layout below; readers refuse files with a larger one.
pub const SCHEMA_VERSION: u32 = 1;

/// One channel: its topic, schema name and schema.
pub(crate) struct ChannelSpec {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: Value,
}

fn numbers() -> Value {
    json!({"type": "array", "items": {"type": "number"}})
}

fn count() -> Value {
    json!({"type": "integer", "minimum": 0})
}

fn object(title: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn time() -> Value {
    json!({
        "type": "object",
        "properties": {"sec": count(), "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
        "required": ["sec", "nsec"],
    })
}

fn vector3() -> Value {
    json!({
        "type": "object",
        "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
        "required": ["x", "y", "z"],
    })
}

fn quaternion() -> Value {
    json!({
        "type": "object",
        "properties": {
            "x": {"type": "number"}, "y": {"type": "number"},
            "z": {"type": "number"}, "w": {"type": "number"}
        },
        "required": ["x", "y", "z", "w"],
    })
}

/// Every channel rfx writes, in the order they are registered.
pub(crate) fn channels() -> Vec<ChannelSpec> {
    let episode_step = |extra: Value| {
        let mut p = json!({"episode": count(), "step": count(), "time": {"type": "number"}});
        if let (Some(p), Some(e)) = (p.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        p
    };
    vec![
        ChannelSpec {
            topic: "/run/config",
            schema_name: "rfx.RunConfig",
            schema: object(
                "rfx.RunConfig",
                json!({
                    "schema_version": count(),
                    "rfx_version": {"type": "string"},
                    "seed": count(),
                    "strategy": {"type": "string"},
                    "system": {
                        "type": "object",
                        "properties": {
                            "name": {"type": "string"},
                            "observation_dim": count(),
                            "action_dim": count(),
                            "dt": {"type": "number"},
                            "action_low": numbers(),
                            "action_high": numbers()
                        },
                        "required": ["name", "observation_dim", "action_dim", "dt"]
                    },
                    "model": {"type": "string"},
                    "tasks": {"type": "array", "items": {"type": "string"}},
                    "evaluation_sets": {"type": "array", "items": {"type": "string"}},
                    "config": {"type": "object"}
                }),
            ),
        },
        ChannelSpec {
            topic: "/trajectory",
            schema_name: "rfx.Transition",
            schema: object(
                "rfx.Transition",
                episode_step(json!({
                    "observation": numbers(),
                    "action": numbers(),
                    "next_observation": numbers(),
                    "terminated": {"type": "boolean"},
                    "rewards": {"type": "object", "additionalProperties": {"type": "number"}}
                })),
            ),
        },
        ChannelSpec {
            topic: "/uncertainty",
            schema_name: "rfx.Uncertainty",
            schema: object(
                "rfx.Uncertainty",
                episode_step(json!({
                    "epistemic_std": numbers(),
                    "aleatoric_std": numbers(),
                    "predicted_delta": numbers(),
                    "prediction_error": numbers(),
                    "information_gain": {"type": "number"}
                })),
            ),
        },
        ChannelSpec {
            topic: "/plan",
            schema_name: "rfx.Plan",
            schema: object(
                "rfx.Plan",
                episode_step(json!({
                    "strategy": {"type": "string"},
                    "value": {"type": "number"},
                    "iterations": count(),
                    "candidates": count(),
                    "seconds": {"type": "number"},
                    "eta": numbers()
                })),
            ),
        },
        ChannelSpec {
            topic: "/model",
            schema_name: "rfx.ModelFit",
            schema: object(
                "rfx.ModelFit",
                json!({
                    "episode": count(),
                    "time": {"type": "number"},
                    "train_size": count(),
                    "holdout_size": count(),
                    "loss": {"type": "number"},
                    "alpha": numbers(),
                    "coverage": numbers(),
                    "fit_seconds": {"type": "number"}
                }),
            ),
        },
        ChannelSpec {
            topic: "/metrics",
            schema_name: "rfx.EpisodeMetrics",
            schema: object(
                "rfx.EpisodeMetrics",
                json!({
                    "episode": count(),
                    "time": {"type": "number"},
                    "uncertainty": {"type": "array", "items": {
                        "type": "object",
                        "properties": {
                            "set": {"type": "string"},
                            "max": {"type": "number"},
                            "mean": {"type": "number"}
                        },
                        "required": ["set", "max", "mean"]
                    }},
                    "zero_shot": {"type": "array", "items": {
                        "type": "object",
                        "properties": {"task": {"type": "string"}, "return": {"type": "number"}},
                        "required": ["task", "return"]
                    }},
                    "information_gain": {"type": "number"},
                    "plan_seconds": {"type": "number"},
                    "zero_shot_seconds": {"type": "number"},
                    "violations": {"type": ["integer", "null"], "minimum": 0},
                    "interventions": {"type": ["integer", "null"], "minimum": 0}
                }),
            ),
        },
        ChannelSpec {
            topic: "/sigma_map",
            schema_name: "rfx.SigmaMap",
            schema: object(
                "rfx.SigmaMap",
                json!({
                    "episode": count(),
                    "time": {"type": "number"},
                    "x_name": {"type": "string"},
                    "y_name": {"type": "string"},
                    "x": numbers(),
                    "y": numbers(),
                    "sigma": {"type": "array", "items": numbers()}
                }),
            ),
        },
        ChannelSpec {
            topic: "/results",
            schema_name: "rfx.Result",
            schema: object(
                "rfx.Result",
                json!({
                    "kind": {"type": "string"},
                    "time": {"type": "number"},
                    "result": {"type": "object"}
                }),
            ),
        },
        ChannelSpec {
            topic: "/run/end",
            schema_name: "rfx.RunEnd",
            schema: object(
                "rfx.RunEnd",
                json!({
                    "status": {"enum": ["completed", "failed"]},
                    "episodes": count(),
                    "error": {"type": ["string", "null"]}
                }),
            ),
        },
        ChannelSpec {
            topic: "/tf",
            schema_name: "foxglove.FrameTransforms",
            schema: object(
                "foxglove.FrameTransforms",
                json!({
                    "transforms": {"type": "array", "items": {
                        "type": "object",
                        "properties": {
                            "timestamp": time(),
                            "parent_frame_id": {"type": "string"},
                            "child_frame_id": {"type": "string"},
                            "translation": vector3(),
                            "rotation": quaternion()
                        },
                        "required": ["timestamp", "parent_frame_id", "child_frame_id",
                                     "translation", "rotation"]
                    }}
                }),
            ),
        },
        ChannelSpec {
            topic: "/scene",
            schema_name: "foxglove.SceneUpdate",
            schema: object(
                "foxglove.SceneUpdate",
                json!({
                    "deletions": {"type": "array"},
                    "entities": {"type": "array", "items": {
                        "type": "object",
                        "properties": {
                            "timestamp": time(),
                            "frame_id": {"type": "string"},
                            "id": {"type": "string"},
                            "lifetime": time(),
                            "frame_locked": {"type": "boolean"},
                            "cubes": {"type": "array", "items": {
                                "type": "object",
                                "properties": {
                                    "pose": {
                                        "type": "object",
                                        "properties": {
                                            "position": vector3(),
                                            "orientation": quaternion()
                                        },
                                        "required": ["position", "orientation"]
                                    },
                                    "size": vector3(),
                                    "color": {"type": "object"}
                                },
                                "required": ["pose", "size", "color"]
                            }}
                        },
                        "required": ["timestamp", "frame_id", "id", "cubes"]
                    }}
                }),
            ),
        },
    ]
}
