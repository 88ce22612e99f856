//! MCAP logs of a run for Foxglove (feature `mcap`): JSON messages with
//! `jsonschema` schemas, zstd chunks, the run's provenance as metadata, written
//! to `PATH.partial` and renamed when finished; [`recover`] makes a valid
//! file of every complete chunk of a log whose writer was killed.
//!
//! # Channels (one message each per recorded step)
//!
//! - `/joints` (`excav.Joints`): `t_s`, `q1..q3`, `qd1..qd3`, `tau1..tau3`
//! - `/tip` (`excav.Tip`): `t_s`, `tip_x, tip_y`, `tip_*_des`, `tip_*_cmd`, `depth_err`
//! - `/soil` (`excav.Soil`): `t_s`, `f_x, f_y`, `f_bk_*`, `env_*`, `in_soil`, `failures`
//! - `/controller` (`excav.Controller`): `t_s`, `x_f, y_f`, `fhat_*`, `beta_*`,
//!   `d_*`, `kp_*`, `kv_*`
//! - `/tf` (`foxglove.FrameTransforms`): world → base → boom → stick → bucket → tip
//! - `/scene` (`foxglove.SceneUpdate`): entities `ground`, `desired_path` (line
//!   and the desired tip now), `links` (boom and stick, joints), `bucket`
//!   (outline in the bucket frame), `setpoint` (ρ_env, and the soil spring to
//!   the tip while in soil), `command` (x_c), `force` (F_c arrow at the tip)
//!
//! The `excav.*` schemas are flat, with the column names of docs/conventions.md "Names"
//! ([`super::COLUMNS`]) and the values of [`super::row_values`], so the Plot
//! panel takes paths such as `/tip.depth_err`; `in_soil` is a boolean and
//! `failures` an integer. Log time = publish time = the simulated time in ns
//! (Foxglove shows a 1970 date).
//!
//! # Geometry
//!
//! The arm is planar in sim x (right) / y (up); Foxglove's world has z up, so
//! sim (x, y) is world (x, 0, y), and a counter-clockwise joint angle θ is a
//! rotation about world −y: q = (0, sin(−θ/2), 0, cos(−θ/2)). Each frame's x
//! axis runs along its link: boom (θ1 at the base), stick (l1 along boom x,
//! θ2), bucket (l2 along stick x, θ3), tip (l3 along bucket x).

use super::json::Json;
use super::{AtomicFile, COLUMNS, PartialFile, row_values};
use crate::arm::Arm;
use crate::error::{Error, Result};
use crate::sim::{Recorder, Simulator, StepRecord};
use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::{Compression, McapError, WriteOptions, Writer};
use nalgebra::{Vector2, Vector3};
use std::collections::BTreeMap;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Name of the MCAP metadata record holding the provenance.
pub const METADATA_NAME: &str = "excav";

/// Length of the F_c arrow per newton, m/N (100 N draws 0.5 m).
pub const FORCE_ARROW_M_PER_N: f64 = 0.005;

/// How a custom field is typed in its schema.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Number,
    Boolean,
    Count,
}

/// One flat custom channel: its topic, schema name and fields (column, description).
struct Group {
    topic: &'static str,
    schema: &'static str,
    description: &'static str,
    fields: &'static [(&'static str, Kind, &'static str)],
}

use Kind::{Boolean, Count, Number};

const T_S: (&str, Kind, &str) = ("t_s", Number, "simulated time t, s");

/// The custom channels; together their fields are [`COLUMNS`] (`t_s` in each).
const GROUPS: [Group; 4] = [
    Group {
        topic: "/joints",
        schema: "excav.Joints",
        description: "Joint state of the planar 3-link arm (relative joint angles)",
        fields: &[
            T_S,
            ("q1", Number, "boom angle from the base x axis, rad"),
            ("q2", Number, "stick angle relative to the boom, rad"),
            ("q3", Number, "bucket angle relative to the stick, rad"),
            ("qd1", Number, "boom joint rate, rad/s"),
            ("qd2", Number, "stick joint rate, rad/s"),
            ("qd3", Number, "bucket joint rate, rad/s"),
            (
                "tau1",
                Number,
                "boom torque held over the control period, N m",
            ),
            (
                "tau2",
                Number,
                "stick torque held over the control period, N m",
            ),
            (
                "tau3",
                Number,
                "bucket torque held over the control period, N m",
            ),
        ],
    },
    Group {
        topic: "/tip",
        schema: "excav.Tip",
        description: "Bucket tip: actual, desired and commanded positions, errors from the path",
        fields: &[
            T_S,
            ("tip_x", Number, "actual tip x, m"),
            ("tip_y", Number, "actual tip y, m"),
            ("tip_x_des", Number, "desired tip x, m"),
            ("tip_y_des", Number, "desired tip y, m"),
            ("tip_x_cmd", Number, "commanded tip x_c = x_d - x_f, m"),
            ("tip_y_cmd", Number, "commanded tip y_c = y_d - y_f, m"),
            (
                "depth_err",
                Number,
                "depth error e = tip_y - tip_y_des, m (positive: shallower than desired)",
            ),
            ("bucket_des", Number, "desired bucket absolute angle, rad"),
            (
                "normal_err",
                Number,
                "tracking error normal to the path, m (positive: above it)",
            ),
            (
                "lag",
                Number,
                "lag along the path, m (positive: the tip trails the desired point)",
            ),
        ],
    },
    Group {
        topic: "/soil",
        schema: "excav.Soil",
        description: "Soil contact: measured force, ratchet set point, failures",
        fields: &[
            T_S,
            (
                "f_x",
                Number,
                "measured F_c x (bucket on soil, carried inertia included), N",
            ),
            ("f_y", Number, "measured F_c y, N"),
            (
                "f_bk_x",
                Number,
                "ratcheted spring-damper part F_BK of F_c, x, N",
            ),
            (
                "f_bk_y",
                Number,
                "ratcheted spring-damper part F_BK of F_c, y, N",
            ),
            (
                "f_sensor_x",
                Number,
                "wrist sensor reading of F_c x (what the controller reads), N",
            ),
            ("f_sensor_y", Number, "wrist sensor reading of F_c y, N"),
            ("env_x", Number, "soil spring set point rho_env x, m"),
            ("env_y", Number, "soil spring set point rho_env y, m"),
            ("in_soil", Boolean, "whether the tip is in soil"),
            ("failures", Count, "soil failures (set-point resets) so far"),
        ],
    },
    Group {
        topic: "/controller",
        schema: "excav.Controller",
        description: "Controller internals: accommodation, filtered force, beta, adaptive gains",
        fields: &[
            T_S,
            ("x_f", Number, "position accommodation x_f, m"),
            ("y_f", Number, "position accommodation y_f, m"),
            ("fhat_x", Number, "filtered force F_hat x, N"),
            ("fhat_y", Number, "filtered force F_hat y, N"),
            (
                "beta_x",
                Number,
                "nonlinear compliance gain beta(F_hat) x, m/N",
            ),
            (
                "beta_y",
                Number,
                "nonlinear compliance gain beta(F_hat) y, m/N",
            ),
            ("d_x", Number, "adaptive offset d x, m"),
            ("d_y", Number, "adaptive offset d y, m"),
            ("kp_x", Number, "adaptive proportional gain k_p x, 1"),
            ("kp_y", Number, "adaptive proportional gain k_p y, 1"),
            ("kv_x", Number, "adaptive rate gain k_v x, s"),
            ("kv_y", Number, "adaptive rate gain k_v y, s"),
        ],
    },
];

/// Topic of the frame transforms.
pub const TF_TOPIC: &str = "/tf";
/// Topic of the 3D scene.
pub const SCENE_TOPIC: &str = "/scene";

/// The topics and schema names of every channel, in channel-id order.
pub fn channels() -> [(&'static str, &'static str); 6] {
    [
        (GROUPS[0].topic, GROUPS[0].schema),
        (GROUPS[1].topic, GROUPS[1].schema),
        (GROUPS[2].topic, GROUPS[2].schema),
        (GROUPS[3].topic, GROUPS[3].schema),
        (TF_TOPIC, FRAME_TRANSFORMS.title),
        (SCENE_TOPIC, SCENE_UPDATE.title),
    ]
}

// ---------------------------------------------------------------------------
// Schemas: the Foxglove shapes we write, as data, emitted by one function.
// ---------------------------------------------------------------------------

/// A JSON Schema type.
enum Ty {
    Number,
    Integer,
    /// Integer ≥ 0.
    Count,
    /// Integer in 0..=999_999_999.
    Nanos,
    String,
    Base64,
    Boolean,
    Object(&'static Obj),
    Array(&'static Ty),
    /// One of named integer constants.
    Enum(&'static [(&'static str, i64)]),
}

/// An object type: every property is required, no others are allowed.
struct Obj {
    title: &'static str,
    props: &'static [(&'static str, Ty)],
}

const TIME: Obj = Obj {
    title: "time",
    props: &[("sec", Ty::Count), ("nsec", Ty::Nanos)],
};
const DURATION: Obj = Obj {
    title: "duration",
    props: &[("sec", Ty::Integer), ("nsec", Ty::Nanos)],
};
const VECTOR3: Obj = Obj {
    title: "foxglove.Vector3",
    props: &[("x", Ty::Number), ("y", Ty::Number), ("z", Ty::Number)],
};
const POINT3: Obj = Obj {
    title: "foxglove.Point3",
    props: VECTOR3.props,
};
const QUATERNION: Obj = Obj {
    title: "foxglove.Quaternion",
    props: &[
        ("x", Ty::Number),
        ("y", Ty::Number),
        ("z", Ty::Number),
        ("w", Ty::Number),
    ],
};
const POSE: Obj = Obj {
    title: "foxglove.Pose",
    props: &[
        ("position", Ty::Object(&VECTOR3)),
        ("orientation", Ty::Object(&QUATERNION)),
    ],
};
const COLOR: Obj = Obj {
    title: "foxglove.Color",
    props: &[
        ("r", Ty::Number),
        ("g", Ty::Number),
        ("b", Ty::Number),
        ("a", Ty::Number),
    ],
};
const KEY_VALUE: Obj = Obj {
    title: "foxglove.KeyValuePair",
    props: &[("key", Ty::String), ("value", Ty::String)],
};
const ARROW: Obj = Obj {
    title: "foxglove.ArrowPrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("shaft_length", Ty::Number),
        ("shaft_diameter", Ty::Number),
        ("head_length", Ty::Number),
        ("head_diameter", Ty::Number),
        ("color", Ty::Object(&COLOR)),
    ],
};
const CUBE: Obj = Obj {
    title: "foxglove.CubePrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("size", Ty::Object(&VECTOR3)),
        ("color", Ty::Object(&COLOR)),
    ],
};
const SPHERE: Obj = Obj {
    title: "foxglove.SpherePrimitive",
    props: CUBE.props,
};
const CYLINDER: Obj = Obj {
    title: "foxglove.CylinderPrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("size", Ty::Object(&VECTOR3)),
        ("bottom_scale", Ty::Number),
        ("top_scale", Ty::Number),
        ("color", Ty::Object(&COLOR)),
    ],
};
const LINE: Obj = Obj {
    title: "foxglove.LinePrimitive",
    props: &[
        (
            "type",
            Ty::Enum(&[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)]),
        ),
        ("pose", Ty::Object(&POSE)),
        ("thickness", Ty::Number),
        ("scale_invariant", Ty::Boolean),
        ("points", Ty::Array(&Ty::Object(&POINT3))),
        ("color", Ty::Object(&COLOR)),
        ("colors", Ty::Array(&Ty::Object(&COLOR))),
        ("indices", Ty::Array(&Ty::Count)),
    ],
};
const TRIANGLES: Obj = Obj {
    title: "foxglove.TriangleListPrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("points", Ty::Array(&Ty::Object(&POINT3))),
        ("color", Ty::Object(&COLOR)),
        ("colors", Ty::Array(&Ty::Object(&COLOR))),
        ("indices", Ty::Array(&Ty::Count)),
    ],
};
const TEXT: Obj = Obj {
    title: "foxglove.TextPrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("billboard", Ty::Boolean),
        ("font_size", Ty::Number),
        ("scale_invariant", Ty::Boolean),
        ("color", Ty::Object(&COLOR)),
        ("text", Ty::String),
    ],
};
const MODEL: Obj = Obj {
    title: "foxglove.ModelPrimitive",
    props: &[
        ("pose", Ty::Object(&POSE)),
        ("scale", Ty::Object(&VECTOR3)),
        ("color", Ty::Object(&COLOR)),
        ("override_color", Ty::Boolean),
        ("url", Ty::String),
        ("media_type", Ty::String),
        ("data", Ty::Base64),
    ],
};
const ENTITY: Obj = Obj {
    title: "foxglove.SceneEntity",
    props: &[
        ("timestamp", Ty::Object(&TIME)),
        ("frame_id", Ty::String),
        ("id", Ty::String),
        ("lifetime", Ty::Object(&DURATION)),
        ("frame_locked", Ty::Boolean),
        ("metadata", Ty::Array(&Ty::Object(&KEY_VALUE))),
        ("arrows", Ty::Array(&Ty::Object(&ARROW))),
        ("cubes", Ty::Array(&Ty::Object(&CUBE))),
        ("spheres", Ty::Array(&Ty::Object(&SPHERE))),
        ("cylinders", Ty::Array(&Ty::Object(&CYLINDER))),
        ("lines", Ty::Array(&Ty::Object(&LINE))),
        ("triangles", Ty::Array(&Ty::Object(&TRIANGLES))),
        ("texts", Ty::Array(&Ty::Object(&TEXT))),
        ("models", Ty::Array(&Ty::Object(&MODEL))),
    ],
};
const DELETION: Obj = Obj {
    title: "foxglove.SceneEntityDeletion",
    props: &[
        ("timestamp", Ty::Object(&TIME)),
        ("type", Ty::Enum(&[("MATCHING_ID", 0), ("ALL", 1)])),
        ("id", Ty::String),
    ],
};
const SCENE_UPDATE: Obj = Obj {
    title: "foxglove.SceneUpdate",
    props: &[
        ("deletions", Ty::Array(&Ty::Object(&DELETION))),
        ("entities", Ty::Array(&Ty::Object(&ENTITY))),
    ],
};
const FRAME_TRANSFORM: Obj = Obj {
    title: "foxglove.FrameTransform",
    props: &[
        ("timestamp", Ty::Object(&TIME)),
        ("parent_frame_id", Ty::String),
        ("child_frame_id", Ty::String),
        ("translation", Ty::Object(&VECTOR3)),
        ("rotation", Ty::Object(&QUATERNION)),
    ],
};
const FRAME_TRANSFORMS: Obj = Obj {
    title: "foxglove.FrameTransforms",
    props: &[("transforms", Ty::Array(&Ty::Object(&FRAME_TRANSFORM)))],
};

/// Opens `{"type":name` for the caller to complete and close.
fn typed<'a>(j: &'a mut Json, name: &str) -> &'a mut Json {
    j.begin_object().field_str("type", name)
}

fn emit_type(j: &mut Json, ty: &Ty) {
    match ty {
        Ty::Number => typed(j, "number").end_object(),
        Ty::Integer => typed(j, "integer").end_object(),
        Ty::Count => typed(j, "integer").field_u64("minimum", 0).end_object(),
        Ty::Nanos => typed(j, "integer")
            .field_u64("minimum", 0)
            .field_u64("maximum", 999_999_999)
            .end_object(),
        Ty::String => typed(j, "string").end_object(),
        Ty::Base64 => typed(j, "string")
            .field_str("contentEncoding", "base64")
            .end_object(),
        Ty::Boolean => typed(j, "boolean").end_object(),
        Ty::Array(items) => {
            typed(j, "array").key("items");
            emit_type(j, items);
            j.end_object()
        }
        Ty::Object(o) => {
            emit_object(j, o, None);
            j
        }
        Ty::Enum(consts) => {
            j.begin_object().key("oneOf").begin_array();
            for (name, v) in *consts {
                j.begin_object()
                    .field_str("title", name)
                    .key("const")
                    .i64(*v);
                j.end_object();
            }
            j.end_array().end_object()
        }
    };
}

fn emit_object(j: &mut Json, o: &Obj, description: Option<&str>) {
    j.begin_object();
    j.field_str("title", o.title);
    if let Some(d) = description {
        j.field_str("description", d);
    }
    j.field_str("type", "object")
        .key("properties")
        .begin_object();
    for (k, ty) in o.props {
        j.key(k);
        emit_type(j, ty);
    }
    j.end_object().key("required").begin_array();
    for (k, _) in o.props {
        j.str(k);
    }
    j.end_array().field_bool("additionalProperties", false);
    j.end_object();
}

fn group_schema(g: &Group) -> String {
    let mut j = Json::new();
    j.begin_object();
    j.field_str("title", g.schema)
        .field_str("description", g.description);
    j.field_str("type", "object")
        .key("properties")
        .begin_object();
    for (name, kind, doc) in g.fields {
        j.key(name);
        match kind {
            Number => typed(&mut j, "number"),
            Boolean => typed(&mut j, "boolean"),
            Count => typed(&mut j, "integer").field_u64("minimum", 0),
        };
        j.field_str("description", doc).end_object();
    }
    j.end_object().key("required").begin_array();
    for (name, _, _) in g.fields {
        j.str(name);
    }
    j.end_array().field_bool("additionalProperties", false);
    j.end_object();
    j.as_str().to_owned()
}

/// The JSON Schema text stored for `schema_name` (one of [`channels`]).
pub fn schema_text(schema_name: &str) -> Option<String> {
    if let Some(g) = GROUPS.iter().find(|g| g.schema == schema_name) {
        return Some(group_schema(g));
    }
    let (o, doc) = match schema_name {
        "foxglove.FrameTransforms" => (&FRAME_TRANSFORMS, "excav arm frames"),
        "foxglove.SceneUpdate" => (&SCENE_UPDATE, "excav arm, bucket, ground and path"),
        _ => return None,
    };
    let mut j = Json::new();
    emit_object(&mut j, o, Some(doc));
    Some(j.as_str().to_owned())
}

// ---------------------------------------------------------------------------
// Message pieces
// ---------------------------------------------------------------------------

/// RGBA in 0..1.
type Rgba = [f64; 4];

const GROUND_COLOR: Rgba = [0.55, 0.4, 0.25, 1.0];
const PATH_COLOR: Rgba = [0.2, 0.8, 0.3, 1.0];
const ARM_COLOR: Rgba = [0.95, 0.7, 0.1, 1.0];
const JOINT_COLOR: Rgba = [0.3, 0.3, 0.3, 1.0];
const BUCKET_COLOR: Rgba = [0.85, 0.5, 0.1, 1.0];
const SETPOINT_COLOR: Rgba = [0.9, 0.2, 0.2, 1.0];
const COMMAND_COLOR: Rgba = [0.2, 0.4, 0.95, 1.0];
const FORCE_COLOR: Rgba = [0.85, 0.2, 0.85, 1.0];

/// A simulated time as Foxglove's `{sec, nsec}`.
#[derive(Debug, Clone, Copy)]
struct Stamp {
    ns: u64,
}

/// Simulated time `t_s` (≥ 0) in ns, rounded.
pub fn time_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// The latest start time [`parse_start_time`] accepts: 2199-12-31T23:59:59Z,
/// in Unix seconds (so that start + simulated time, in ns, stays inside the
/// i64 that many MCAP tools read log times into, for 60 years of simulation).
pub const START_TIME_MAX_S: u64 = 7_258_118_399;

/// The words a log's start time may be given in (for error messages).
pub const START_TIME_FORMS: &str = "epoch (the default: 1970-01-01T00:00:00Z), now, Unix seconds \
     (e.g. 1765000000 or 1765000000.25), or a UTC time YYYY-MM-DDTHH:MM:SS[.fff]Z, \
     up to 2199-12-31T23:59:59Z";

/// The wall-clock time, in Unix ns, that simulated t = 0 is logged at:
/// `epoch` (0), `now`, Unix seconds, or UTC `YYYY-MM-DDTHH:MM:SS[.f]Z`
/// (RFC 3339 with the `Z` offset). `key` names the setting in the error.
pub fn parse_start_time(key: &str, text: &str) -> Result<u64> {
    let shown: String = if text.chars().count() > 64 {
        text.chars().take(64).chain("…".chars()).collect()
    } else {
        text.to_owned()
    };
    let bad = || Error::invalid(key, &shown, START_TIME_FORMS);
    let t = text.trim();
    if t == "epoch" {
        return Ok(0);
    }
    if t == "now" {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_err(|_| bad())?;
        return Ok(d.as_secs() * 1_000_000_000 + u64::from(d.subsec_nanos()));
    }
    // Whole seconds and a fraction (up to ns), from "S[.F]".
    let seconds = |s: &str| -> Option<(u64, u64)> {
        let (whole, frac) = s.split_once('.').unwrap_or((s, ""));
        let digits = |d: &str| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit());
        if !digits(whole) || !(frac.is_empty() || digits(frac)) || frac.len() > 9 {
            return None;
        }
        let w: u64 = whole.parse().ok()?;
        let f: u64 = if frac.is_empty() {
            0
        } else {
            format!("{frac:0<9}").parse().ok()?
        };
        Some((w, f))
    };
    let (secs, nanos) = if let Some(date) = t.strip_suffix('Z').or_else(|| t.strip_suffix('z')) {
        // YYYY-MM-DDTHH:MM:SS[.f]
        let (day, time) = date.split_once(['T', 't', ' ']).ok_or_else(bad)?;
        let ymd: Vec<&str> = day.split('-').collect();
        let hms: Vec<&str> = time.split(':').collect();
        if ymd.len() != 3 || hms.len() != 3 || ymd[0].len() != 4 || ymd[1].len() != 2 {
            return Err(bad());
        }
        // A field of 2 or 4 digits within lo..=hi.
        let num = |s: &str, lo: u64, hi: u64| -> Option<u64> {
            let digits = matches!(s.len(), 2 | 4) && s.bytes().all(|b| b.is_ascii_digit());
            let v: u64 = s.parse().ok().filter(|_| digits)?;
            (lo..=hi).contains(&v).then_some(v)
        };
        let y = num(ymd[0], 1970, 2199).ok_or_else(bad)?;
        let m = num(ymd[1], 1, 12).ok_or_else(bad)?;
        let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
        let month_days = [
            31,
            if leap { 29 } else { 28 },
            31,
            30,
            31,
            30,
            31,
            31,
            30,
            31,
            30,
            31,
        ];
        let d = num(ymd[2], 1, month_days[(m - 1) as usize]).ok_or_else(bad)?;
        let hh = num(hms[0], 0, 23).ok_or_else(bad)?;
        let mm = num(hms[1], 0, 59).ok_or_else(bad)?;
        let (ss, nanos) = seconds(hms[2])
            .filter(|(s, _)| *s <= 59 && hms[2].len() >= 2)
            .ok_or_else(bad)?;
        // Days since 1970-01-01 (proleptic Gregorian).
        let days_before_year = |y: u64| {
            let p = y - 1;
            365 * (y - 1970) + (p / 4 - p / 100 + p / 400) - (1969 / 4 - 1969 / 100 + 1969 / 400)
        };
        let days = days_before_year(y) + month_days[..(m - 1) as usize].iter().sum::<u64>() + d - 1;
        (((days * 24 + hh) * 60 + mm) * 60 + ss, nanos)
    } else {
        seconds(t).ok_or_else(bad)?
    };
    if secs > START_TIME_MAX_S || (secs == START_TIME_MAX_S && nanos > 0) {
        return Err(bad());
    }
    Ok(secs * 1_000_000_000 + nanos)
}

fn stamp(j: &mut Json, key: &str, s: Stamp) {
    j.key(key).begin_object();
    j.field_u64("sec", s.ns / 1_000_000_000)
        .field_u64("nsec", s.ns % 1_000_000_000);
    j.end_object();
}

fn xyz(j: &mut Json, key: Option<&str>, p: [f64; 3]) {
    if let Some(k) = key {
        j.key(k);
    }
    j.begin_object();
    j.field_f64("x", p[0])
        .field_f64("y", p[1])
        .field_f64("z", p[2]);
    j.end_object();
}

/// Sim-plane point (x, y) in the world: (x, 0, y).
fn world(p: &Vector2<f64>) -> [f64; 3] {
    [p[0], 0.0, p[1]]
}

/// The rotation by the sim-plane angle `theta` (counter-clockwise): about world −y.
pub fn planar_rotation(theta: f64) -> [f64; 4] {
    let (s, c) = (-0.5 * theta).sin_cos();
    // `+ 0.0` writes θ = 0 as y = 0 rather than −0.
    [0.0, s + 0.0, 0.0, c]
}

fn quat(j: &mut Json, key: &str, q: [f64; 4]) {
    j.key(key).begin_object();
    j.field_f64("x", q[0])
        .field_f64("y", q[1])
        .field_f64("z", q[2])
        .field_f64("w", q[3]);
    j.end_object();
}

fn color(j: &mut Json, c: Rgba) {
    j.key("color").begin_object();
    j.field_f64("r", c[0])
        .field_f64("g", c[1])
        .field_f64("b", c[2])
        .field_f64("a", c[3]);
    j.end_object();
}

fn pose(j: &mut Json, position: [f64; 3], angle: f64) {
    j.key("pose").begin_object();
    xyz(j, Some("position"), position);
    quat(j, "orientation", planar_rotation(angle));
    j.end_object();
}

/// A line primitive (0 strip, 1 loop) through `points`, in its entity's frame.
fn line(j: &mut Json, kind: u64, thickness: f64, c: Rgba, points: &[[f64; 3]]) {
    j.begin_object();
    j.field_u64("type", kind);
    pose(j, [0.0; 3], 0.0);
    j.field_f64("thickness", thickness)
        .field_bool("scale_invariant", false);
    j.key("points").begin_array();
    for p in points {
        xyz(j, None, *p);
    }
    j.end_array();
    color(j, c);
    j.key("colors").begin_array().end_array();
    j.key("indices").begin_array().end_array();
    j.end_object();
}

fn sphere(j: &mut Json, at: [f64; 3], diameter: f64, c: Rgba) {
    j.begin_object();
    pose(j, at, 0.0);
    xyz(j, Some("size"), [diameter; 3]);
    color(j, c);
    j.end_object();
}

/// An arrow from `at` along the sim-plane angle `angle`, `length` m overall.
fn arrow(j: &mut Json, at: [f64; 3], angle: f64, length: f64, c: Rgba) {
    let head = (0.3 * length).min(0.08);
    j.begin_object();
    pose(j, at, angle);
    j.field_f64("shaft_length", length - head)
        .field_f64("shaft_diameter", 0.02)
        .field_f64("head_length", head)
        .field_f64("head_diameter", 0.05);
    color(j, c);
    j.end_object();
}

fn none(_: &mut Json) {}

/// A scene entity with every field its schema requires; the closures write
/// the items of the arrows, spheres and lines arrays (the others stay empty).
#[allow(clippy::too_many_arguments)]
fn entity(
    j: &mut Json,
    s: Stamp,
    frame: &str,
    id: &str,
    what: &str,
    arrows: impl FnOnce(&mut Json),
    spheres: impl FnOnce(&mut Json),
    lines: impl FnOnce(&mut Json),
) {
    j.begin_object();
    stamp(j, "timestamp", s);
    j.field_str("frame_id", frame).field_str("id", id);
    j.key("lifetime").begin_object();
    j.field_u64("sec", 0).field_u64("nsec", 0);
    j.end_object();
    j.field_bool("frame_locked", frame != "world");
    j.key("metadata").begin_array();
    j.begin_object()
        .field_str("key", "what")
        .field_str("value", what);
    j.end_object().end_array();
    j.key("arrows").begin_array();
    arrows(j);
    j.end_array();
    j.key("cubes").begin_array().end_array();
    j.key("spheres").begin_array();
    spheres(j);
    j.end_array();
    j.key("cylinders").begin_array().end_array();
    j.key("lines").begin_array();
    lines(j);
    j.end_array();
    for k in ["triangles", "texts", "models"] {
        j.key(k).begin_array().end_array();
    }
    j.end_object();
}

/// The static lines of the scene besides the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneLines {
    /// The desired tip path as a polyline, m (sim x, y): drawn as it is
    /// ([`crate::control::Path::polyline`]).
    pub desired: Vec<Vector2<f64>>,
    /// Height of the flat ground surface, m; default 0.
    pub ground_y: f64,
}

impl SceneLines {
    /// The desired path and ground of a simulator.
    pub fn of(sim: &Simulator) -> Self {
        SceneLines {
            desired: sim.path().polyline(),
            ground_y: sim.soil().params().ground_y,
        }
    }
}

// ---------------------------------------------------------------------------
// Recovery
// ---------------------------------------------------------------------------

/// What [`recover`] kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recovered {
    /// Messages copied.
    pub messages: u64,
    /// Metadata records copied (excav's provenance among them).
    pub metadata: u64,
    /// Whether reading stopped at a record it could not read (the usual end
    /// of a killed log: the chunk that was still open), not at the file's end.
    pub truncated: bool,
}

/// Writes to `output` (atomically) a valid, indexed MCAP with every schema,
/// channel, metadata record and message of `input` up to the first record
/// that cannot be read: for a log whose writer was killed, every complete
/// chunk. A complete input is copied whole.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered> {
    use ::mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;
    let in_err = |e: std::io::Error| Error::Io {
        path: input.display().to_string(),
        message: e.to_string(),
    };
    let mut src = std::io::BufReader::new(std::fs::File::open(input).map_err(in_err)?);
    let mut file = AtomicFile::create(output)?;
    let err = |e| mcap_err(output, e);
    let mut w = WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .compression_threads(0)
        .library(format!("excav {} (recovered)", crate::VERSION))
        .create(file.writer())
        .map_err(err)?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(1 << 30),
    );
    let mut got = Recovered {
        messages: 0,
        metadata: 0,
        truncated: false,
    };
    let mut magic = false;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let read = loop {
                    match src.read(reader.insert(n)) {
                        Ok(k) => break k,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        Err(e) => return Err(in_err(e)),
                    }
                };
                reader.notify_read(read);
                continue;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => ::mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        let record = match record {
            Ok(r) => r,
            Err(_) if magic => {
                got.truncated = true;
                break;
            }
            Err(e) => {
                return Err(Error::Io {
                    path: input.display().to_string(),
                    message: format!("not an MCAP file ({e})"),
                });
            }
        };
        magic = true;
        use ::mcap::records::Record;
        match record {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .map_err(err)?;
            }
            Record::Channel(c) => {
                w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .map_err(err)?;
            }
            Record::Message { header, data } => {
                w.write_to_known_channel(&header, &data).map_err(err)?;
                got.messages += 1;
            }
            Record::Metadata(m) => {
                w.write_metadata(&m).map_err(err)?;
                got.metadata += 1;
            }
            Record::DataEnd(_) => break,
            _ => {}
        }
    }
    w.finish().map_err(err)?;
    drop(w);
    file.commit()?;
    Ok(got)
}

// ---------------------------------------------------------------------------
// The recorder
// ---------------------------------------------------------------------------

/// The partial file as the MCAP writer's seekable sink.
struct Sink(PartialFile);

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.writer().write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.0.writer().write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0.writer().flush()
    }
}

impl Seek for Sink {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.writer().seek(pos)
    }
}

/// Streams step records to an MCAP file for Foxglove (see the module docs).
///
/// The file is written to `PATH.partial`; [`McapRecorder::finish`] completes
/// and renames it. Dropped unfinished (a failed run), the partial file is
/// removed; [`McapRecorder::keep_partial`] keeps it for [`recover`] (an
/// interrupted run), as does a kill.
pub struct McapRecorder {
    w: Option<Writer<Sink>>,
    path: PathBuf,
    arm: Arm,
    lines: SceneLines,
    /// Channel ids in the order of [`channels`].
    ids: [u16; 6],
    /// For each group, the index in [`COLUMNS`] of each of its fields.
    cols: [Vec<usize>; 4],
    seq: u32,
    json: Json,
    err: Option<Error>,
    /// The carved ground surface in world coordinates (empty: not carving).
    surface: Vec<[f64; 3]>,
    /// The desired path (`lines.desired`) in world coordinates.
    desired: Vec<[f64; 3]>,
    /// The log time of simulated t = 0, Unix ns.
    start_ns: u64,
    /// The simulated time at which the open chunk is ended, s.
    next_chunk_t: f64,
}

/// Simulated time per MCAP chunk, s: the writer ends a chunk (and flushes it
/// to the OS) each simulated second, so the boundaries are the same on every
/// run and a killed run's log is complete up to its last whole second.
pub const CHUNK_PERIOD_S: f64 = 1.0;

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("messages", &(u64::from(self.seq) * 6))
            .field("err", &self.err)
            .finish_non_exhaustive()
    }
}

fn mcap_err(path: &Path, e: McapError) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: format!("MCAP: {e}"),
    }
}

impl McapRecorder {
    /// Opens `path` (atomically) for a run of `arm`, drawing `lines`, and
    /// writes the schemas, channels and the provenance metadata record
    /// [`METADATA_NAME`]: `excav_version`, each `provenance` pair, and
    /// `scenario` (the full scenario text, which `--scenario` reads back).
    pub fn create(
        path: &Path,
        arm: &Arm,
        lines: SceneLines,
        scenario_text: &str,
        provenance: &[(&str, String)],
    ) -> Result<Self> {
        let file = PartialFile::create(path)?;
        let err = |e| mcap_err(path, e);
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // The default is one zstd worker per physical core, which
            // oversubscribes sweeps running one simulation per core.
            .compression_threads(0)
            .library(format!("excav {}", crate::VERSION))
            .create(Sink(file))
            .map_err(err)?;
        let mut ids = [0u16; 6];
        for (id, (topic, schema)) in ids.iter_mut().zip(channels()) {
            let text = schema_text(schema).expect("every channel has a schema");
            let sid = w
                .add_schema(schema, "jsonschema", text.as_bytes())
                .map_err(err)?;
            *id = w
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(err)?;
        }
        let mut metadata = BTreeMap::new();
        metadata.insert("excav_version".to_owned(), crate::VERSION.to_owned());
        for (k, v) in provenance {
            metadata.insert((*k).to_owned(), v.clone());
        }
        metadata.insert("scenario".to_owned(), scenario_text.to_owned());
        w.write_metadata(&Metadata {
            name: METADATA_NAME.to_owned(),
            metadata,
        })
        .map_err(err)?;
        let col = |name: &str| {
            COLUMNS
                .iter()
                .position(|c| *c == name)
                .expect("group fields are columns")
        };
        let cols = GROUPS
            .each_ref()
            .map(|g| g.fields.iter().map(|f| col(f.0)).collect());
        Ok(McapRecorder {
            w: Some(w),
            path: path.to_path_buf(),
            arm: *arm,
            desired: lines.desired.iter().map(world).collect(),
            lines,
            surface: Vec::new(),
            start_ns: 0,
            next_chunk_t: CHUNK_PERIOD_S,
            ids,
            cols,
            seq: 0,
            json: Json::with_capacity(8192),
            err: None,
        })
    }

    /// As [`McapRecorder::create`] for the arm, desired line and ground of `sim`.
    pub fn for_simulator(
        path: &Path,
        sim: &Simulator,
        scenario_text: &str,
        provenance: &[(&str, String)],
    ) -> Result<Self> {
        Self::create(
            path,
            sim.arm(),
            SceneLines::of(sim),
            scenario_text,
            provenance,
        )
    }

    /// Logs simulated t = 0 at `start_ns` Unix ns (default 0: the Unix
    /// epoch), for message log times and header stamps alike; see
    /// [`parse_start_time`].
    pub fn starting_at(mut self, start_ns: u64) -> Self {
        self.start_ns = start_ns;
        self
    }

    /// Completes the file (summary, footer) and renames it into place; the
    /// first write error, if any, instead (and the temporary is removed).
    pub fn finish(self) -> Result<()> {
        self.finish_file()?.commit()
    }

    /// Ends the log (summary and footer written) as an output to commit
    /// with a run's others ([`AtomicFile::commit_all`]: all appear, or
    /// none); dropped uncommitted, the partial file goes.
    pub fn finish_file(mut self) -> Result<AtomicFile> {
        if let Some(e) = self.err.take() {
            return Err(e);
        }
        let mut w = self.w.take().expect("writer present until finish");
        w.finish().map_err(|e| mcap_err(&self.path, e))?;
        Ok(w.into_inner().0.into_atomic())
    }

    /// Stops here and keeps `PATH.partial`, its open chunk ended and flushed
    /// (no summary: [`recover`] completes it); returns its path.
    pub fn keep_partial(mut self) -> Result<std::path::PathBuf> {
        let mut w = self.w.take().expect("writer present until finish");
        w.flush().map_err(|e| mcap_err(&self.path, e))?;
        let mut sink = w.into_inner();
        sink.0.flush()?;
        Ok(sink.0.partial().to_path_buf())
    }

    /// Writes the message in `self.json` on channel `k`, or latches the error.
    fn send(&mut self, k: usize, t_ns: u64) {
        if self.err.is_some() {
            return;
        }
        if !self.json.all_finite() {
            self.err = Some(Error::Io {
                path: self.path.display().to_string(),
                message: format!(
                    "a non-finite value on {} at t = {} s cannot be written as JSON",
                    channels()[k].0,
                    t_ns as f64 * 1e-9
                ),
            });
            return;
        }
        let w = self.w.as_mut().expect("writer present until finish");
        let header = MessageHeader {
            channel_id: self.ids[k],
            sequence: self.seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        if let Err(e) = w.write_to_known_channel(&header, self.json.as_bytes()) {
            self.err = Some(mcap_err(&self.path, e));
        }
    }

    fn write_tf(&mut self, s: Stamp, q: &Vector3<f64>) {
        let l = self.arm.lengths();
        let j = &mut self.json;
        j.clear();
        j.begin_object().key("transforms").begin_array();
        let chain = [
            ("world", "base", 0.0, 0.0),
            ("base", "boom", 0.0, q[0]),
            ("boom", "stick", l[0], q[1]),
            ("stick", "bucket", l[1], q[2]),
            ("bucket", "tip", l[2], 0.0),
        ];
        for (parent, child, along, theta) in chain {
            j.begin_object();
            stamp(j, "timestamp", s);
            j.field_str("parent_frame_id", parent)
                .field_str("child_frame_id", child);
            xyz(j, Some("translation"), [along, 0.0, 0.0]);
            quat(j, "rotation", planar_rotation(theta));
            j.end_object();
        }
        j.end_array().end_object();
    }

    fn write_scene(&mut self, s: Stamp, r: &StepRecord) {
        let pts = self.arm.joint_positions(&r.q);
        let l3 = self.arm.lengths()[2];
        let reach: f64 = self.arm.lengths().iter().sum();
        let lines = &self.lines;
        let j = &mut self.json;
        j.clear();
        j.begin_object();
        j.key("deletions").begin_array().end_array();
        j.key("entities").begin_array();
        let g = lines.ground_y;
        entity(
            j,
            s,
            "world",
            "ground",
            "ground surface (soil.ground_y)",
            none,
            none,
            |j| {
                line(
                    j,
                    0,
                    0.02,
                    GROUND_COLOR,
                    &[[-0.25 * reach, 0.0, g], [1.1 * reach, 0.0, g]],
                )
            },
        );
        if !self.surface.is_empty() {
            let surface = &self.surface;
            entity(
                j,
                s,
                "world",
                "carved_surface",
                "ground surface carved by the bucket (soil.carve)",
                none,
                none,
                |j| line(j, 0, 0.015, CARVED_COLOR, surface),
            );
        }
        entity(
            j,
            s,
            "world",
            "desired_path",
            "desired tip path and the desired tip now",
            none,
            |j| sphere(j, world(&r.tip_des), 0.04, PATH_COLOR),
            |j| line(j, 0, 0.01, PATH_COLOR, &self.desired),
        );
        entity(
            j,
            s,
            "world",
            "links",
            "boom and stick, joints at base, elbow and wrist",
            none,
            |j| {
                for p in &pts[..3] {
                    sphere(j, world(p), 0.08, JOINT_COLOR);
                }
            },
            |j| {
                line(
                    j,
                    0,
                    0.05,
                    ARM_COLOR,
                    &[world(&pts[0]), world(&pts[1]), world(&pts[2])],
                )
            },
        );
        // In the bucket frame: x from the wrist to the tip, z its
        // counter-clockwise normal (the back of the bucket when digging leftwards).
        entity(
            j,
            s,
            "bucket",
            "bucket",
            "bucket outline, wrist to cutting edge",
            none,
            |j| sphere(j, [l3, 0.0, 0.0], 0.035, BUCKET_COLOR),
            |j| {
                let outline = [
                    [0.0, 0.0, 0.0],
                    [0.3 * l3, 0.0, 0.55 * l3],
                    [0.85 * l3, 0.0, 0.4 * l3],
                    [l3, 0.0, 0.0],
                ];
                line(j, 1, 0.025, BUCKET_COLOR, &outline)
            },
        );
        entity(
            j,
            s,
            "world",
            "setpoint",
            "soil spring set point rho_env, and the spring to the tip while in soil",
            none,
            |j| sphere(j, world(&r.env), 0.045, SETPOINT_COLOR),
            |j| {
                if r.in_soil {
                    line(j, 0, 0.008, SETPOINT_COLOR, &[world(&r.env), world(&r.tip)]);
                }
            },
        );
        entity(
            j,
            s,
            "world",
            "command",
            "commanded tip x_c = x_d - x_f",
            none,
            |j| sphere(j, world(&r.tip_cmd), 0.03, COMMAND_COLOR),
            none,
        );
        let f = r.force;
        let len = f.norm() * FORCE_ARROW_M_PER_N;
        entity(
            j,
            s,
            "world",
            "force",
            "measured F_c, bucket on soil (0.005 m/N)",
            |j| {
                if len > 1e-6 {
                    arrow(j, world(&r.tip), f[1].atan2(f[0]), len, FORCE_COLOR);
                }
            },
            none,
            none,
        );
        j.end_array().end_object();
    }
}

/// Colour of the carved surface line.
const CARVED_COLOR: [f64; 4] = [0.85, 0.45, 0.1, 1.0];

impl Recorder for McapRecorder {
    fn terrain(&mut self, terrain: &crate::soil::Terrain) {
        // At most ~500 points: every k-th grid point of the carved surface.
        let g = terrain.carved();
        let n = g.points().count();
        let k = n.div_ceil(500).max(1);
        self.surface = g
            .points()
            .enumerate()
            .filter(|(i, _)| i % k == 0 || *i == n - 1)
            .map(|(_, (x, y))| [x, 0.0, y])
            .collect();
    }

    fn record(&mut self, r: &StepRecord) {
        if self.err.is_some() {
            return;
        }
        let t_ns = self.start_ns.saturating_add(time_ns(r.t));
        let vals = row_values(r);
        for (k, g) in GROUPS.iter().enumerate() {
            let j = &mut self.json;
            j.clear();
            j.begin_object();
            for (&(name, kind, _), &c) in g.fields.iter().zip(&self.cols[k]) {
                let v = vals[c];
                match kind {
                    Number => j.field_f64(name, v),
                    Boolean => j.field_bool(name, v != 0.0),
                    Count => j.field_u64(name, v as u64),
                };
            }
            j.end_object();
            self.send(k, t_ns);
        }
        let s = Stamp { ns: t_ns };
        self.write_tf(s, &r.q);
        self.send(4, t_ns);
        self.write_scene(s, r);
        self.send(5, t_ns);
        self.seq = self.seq.wrapping_add(1);
        if r.t >= self.next_chunk_t && self.err.is_none() {
            self.next_chunk_t = (r.t / CHUNK_PERIOD_S).floor() * CHUNK_PERIOD_S + CHUNK_PERIOD_S;
            let w = self.w.as_mut().expect("writer present until finish");
            if let Err(e) = w.flush() {
                self.err = Some(mcap_err(&self.path, e));
            }
        }
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // Unfinished (a failed run): skip the summary and remove the partial file.
        if let Some(w) = self.w.take() {
            w.into_inner().0.discard();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArmParams;
    use nalgebra::Vector3;

    #[test]
    fn groups_cover_the_columns_once_with_t_s_in_each() {
        let mut seen: Vec<&str> = vec!["t_s"];
        for g in &GROUPS {
            assert_eq!(g.fields[0].0, "t_s", "{}", g.schema);
            seen.extend(g.fields[1..].iter().map(|f| f.0));
        }
        let mut cols = COLUMNS.to_vec();
        cols.sort_unstable();
        seen.sort_unstable();
        assert_eq!(seen, cols);
    }

    /// Rotates `v` by the unit quaternion (x, y, z, w).
    fn rotate(q: [f64; 4], v: Vector3<f64>) -> Vector3<f64> {
        let u = Vector3::new(q[0], q[1], q[2]);
        let w = q[3];
        2.0 * u.dot(&v) * u + (w * w - u.dot(&u)) * v + 2.0 * w * u.cross(&v)
    }

    fn compose(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        let (ua, ub) = (
            Vector3::new(a[0], a[1], a[2]),
            Vector3::new(b[0], b[1], b[2]),
        );
        let u = a[3] * ub + b[3] * ua + ua.cross(&ub);
        [u[0], u[1], u[2], a[3] * b[3] - ua.dot(&ub)]
    }

    #[test]
    fn frame_chain_reproduces_the_joint_positions() {
        let arm = Arm::try_new(ArmParams::default()).unwrap();
        let l = arm.lengths();
        for q in [
            Vector3::new(1.1, -2.1, -0.57),
            Vector3::new(0.3, 0.4, 0.5),
            Vector3::new(-2.0, 1.0, 3.0),
        ] {
            let pts = arm.joint_positions(&q);
            let mut rot = [0.0, 0.0, 0.0, 1.0];
            let mut origin = Vector3::zeros();
            let along = [0.0, l[0], l[1], l[2]];
            let theta = [q[0], q[1], q[2], 0.0];
            for k in 0..4 {
                origin += rotate(rot, Vector3::new(along[k], 0.0, 0.0));
                rot = compose(rot, planar_rotation(theta[k]));
                if k >= 1 {
                    let p = pts[k];
                    assert!(
                        (origin - Vector3::new(p[0], 0.0, p[1])).norm() < 1e-12,
                        "{k}"
                    );
                }
            }
            // The bucket frame's x axis points along the bucket's absolute angle.
            let phi = q.sum();
            let x = rotate(rot, Vector3::x());
            assert!((x - Vector3::new(phi.cos(), 0.0, phi.sin())).norm() < 1e-12);
        }
    }

    #[test]
    fn schemas_are_generated_for_every_channel() {
        for (_, schema) in channels() {
            let text = schema_text(schema).unwrap();
            assert!(
                text.starts_with(&format!("{{\"title\":\"{schema}\"")),
                "{text}"
            );
        }
        let s = schema_text("foxglove.SceneUpdate").unwrap();
        for k in [
            "\"models\"",
            "\"LINE_LOOP\"",
            "\"contentEncoding\":\"base64\"",
        ] {
            assert!(s.contains(k), "{k}");
        }
        assert!(schema_text("foxglove.Nope").is_none());
    }

    #[test]
    fn time_is_rounded_to_whole_ns() {
        assert_eq!(time_ns(0.0), 0);
        assert_eq!(time_ns(0.001 * 3.0), 3_000_000);
        assert_eq!(time_ns(70_000.0 * 0.001), 70_000_000_000);
    }

    #[test]
    fn start_times_parse_as_utc_and_bad_ones_name_the_key() {
        // Expected values from Python's datetime (an independent calendar).
        let s = |t: &str| parse_start_time("--mcap-start", t).unwrap();
        assert_eq!(s("epoch"), 0);
        assert_eq!(s("1970-01-01T00:00:00Z"), 0);
        assert_eq!(s("2026-12-18T01:02:03Z"), 1_797_555_723_000_000_000);
        assert_eq!(s("2000-02-29T23:59:59Z"), 951_868_799_000_000_000);
        assert_eq!(s("2024-03-01T00:00:00Z"), 1_709_251_200_000_000_000);
        assert_eq!(s("2199-12-31T23:59:59Z"), 7_258_118_399_000_000_000);
        assert_eq!(s("2024-03-01T00:00:00.25Z"), 1_709_251_200_250_000_000);
        assert_eq!(s("1765000000"), 1_765_000_000_000_000_000);
        assert_eq!(s("1765000000.000000001"), 1_765_000_000_000_000_001);
        let now = s("now");
        assert!(now > s("2026-01-01T00:00:00Z"), "{now}");
        for bad in [
            "",
            "yesterday",
            "-5",
            "1e9",
            "2023-02-29T00:00:00Z",
            "2024-13-01T00:00:00Z",
            "2024-01-01T24:00:00Z",
            "2024-01-01T00:60:00Z",
            "2024-01-01T00:00:60Z",
            "2024-01-01T00:00:00",
            "2024-01-01T00:00:00+01:00",
            "1969-12-31T23:59:59Z",
            "2200-01-01T00:00:00Z",
            "7258118400",
            "1.0000000001",
            "+1",
        ] {
            let e = parse_start_time("--mcap-start", bad)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("--mcap-start") && e.contains("Unix seconds"),
                "{bad}: {e}"
            );
        }
        let long = "9".repeat(1000);
        let e = parse_start_time("start", &long).unwrap_err().to_string();
        assert!(e.len() < 400, "{e}");
    }
}
