//! Scenarios: plain parameter structs, the built-in paper cases, validation,
//! and the `key = value` text format shared by scenario files, `--set`,
//! `--vary`, `.meta` sidecars and Python.
//!
//! Keys are dotted and grouped by part (`arm.*`, `soil.*`, `control.*`,
//! `path.*`, `sim.*`); [`KEYS`] lists each with its unit and meaning.
//! Every value the paper leaves open is named here with its default and the
//! reason for it (see also docs/paper-reproduction.md).

use crate::actuator::ActuatorParams;
use crate::arm::{Arm, ArmParams, Elbow};
use crate::control::{
    Adaptive, AdaptiveParams, AnyController, Compliance, ComplianceParams, ControllerKind,
    LevelTrench, Pd, PdParams,
};
use crate::error::{Error, Result};
use crate::sensor::SensorParams;
use crate::sim::{SimConfig, Simulator, check_plant_step};
use crate::soil::{ProfileParams, RatchetSoil, Setpoint, SoilParams, Zelenin};
use nalgebra::{Vector2, Vector3};

/// How the x stiffness is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sizing {
    /// `soil.k_x` as given (Table 3); the default.
    Table,
    /// K_x sized so its force at S_dist(path depth) equals Zelenin's P (Eqs. 2–3, 6).
    Zelenin,
}

/// Plant substeps per control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Substeps {
    /// Exactly this many RK4 steps per control period.
    Fixed(u32),
    /// The fewest that are stable against the stiffest soil–arm mode.
    Auto,
}

/// The desired path (a level trench) and its timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathParams {
    /// Start x of the tip, m; default 1.0 (the paper's start point).
    pub start_x: f64,
    /// End x of the tip, m; default 0.5 (not given by the paper).
    pub end_x: f64,
    /// Trench depth below the ground, m; default 0.15 (the paper's 15 cm).
    pub depth: f64,
    /// Duration of the moving phase (minimum-jerk law), s; default 60 (not given by the paper).
    pub duration: f64,
    /// Hold at the end point after the moving phase, s; default 10 (the paper's 70 s time axis).
    pub hold: f64,
    /// Bucket absolute angle φ3, degrees; default −90 (bucket pointing down; not given).
    pub bucket_angle_deg: f64,
    /// IK branch; default up (the paper's figures show an elbow-up arm).
    pub elbow: Elbow,
    /// Passes at increasing depth (the last at `depth`); default 1.
    pub passes: u32,
    /// Transfer between passes (lift, move back, descend), s; default 6.
    pub transfer: f64,
    /// Height of the transfers above the ground, m; default 0.05.
    pub clearance: f64,
}

impl Default for PathParams {
    fn default() -> Self {
        PathParams {
            start_x: 1.0,
            end_x: 0.5,
            depth: 0.15,
            duration: 60.0,
            hold: 10.0,
            bucket_angle_deg: -90.0,
            elbow: Elbow::Up,
            passes: 1,
            transfer: 6.0,
            clearance: 0.05,
        }
    }
}

/// Simulation timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimParams {
    /// Control period, s; default 0.001 (stable and accurate, docs/conventions.md "Numerics").
    pub dt: f64,
    /// Plant RK4 substeps per control period; default 1.
    pub substeps: Substeps,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            dt: 0.001,
            substeps: Substeps::Fixed(1),
        }
    }
}

/// A complete, plain description of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Arm (Table 2).
    pub arm: ArmParams,
    /// Joint actuators: saturation, motor lag, friction (ideal by default).
    pub actuator: ActuatorParams,
    /// Wrist force sensor (ideal by default).
    pub sensor: SensorParams,
    /// Soil (Table 3).
    pub soil: SoilParams,
    /// Soil variation and terrain: layers, rock, random field, surface, carving.
    pub profile: ProfileParams,
    /// How K_x is sized.
    pub sizing: Sizing,
    /// Zelenin's cutting-force parameters (used with `Sizing::Zelenin`; width is `soil.width`).
    pub zelenin: Zelenin,
    /// Which controller runs.
    pub controller: ControllerKind,
    /// PD gains.
    pub pd: PdParams,
    /// Compliance gains.
    pub compliance: ComplianceParams,
    /// Adaptive compliance gains.
    pub adaptive: AdaptiveParams,
    /// Desired path.
    pub path: PathParams,
    /// Timing.
    pub sim: SimParams,
}

/// The built-in scenarios: name and one-line description.
pub const BUILTINS: [(&str, &str); 4] = [
    (
        "paper-moving",
        "the paper's level trench, moving set point (Table 3, moving columns; Figs. 13-18)",
    ),
    (
        "paper-fixed",
        "the paper's level trench, fixed set point (Table 3, fixed columns; Figs. 9-12)",
    ),
    (
        "layered-rock",
        "paper-moving in two layers (1.5x stiffer below 12 cm) with a buried rock at x 0.70-0.75 m",
    ),
    (
        "two-pass",
        "a trench dug in two passes (7.5 cm, then 15 cm) into the surface the first pass carved",
    ),
];

impl Scenario {
    /// The paper's level trench with the moving set point.
    pub fn paper_moving() -> Self {
        Scenario {
            arm: ArmParams::default(),
            actuator: ActuatorParams::default(),
            sensor: SensorParams::default(),
            soil: SoilParams::paper_moving(),
            profile: ProfileParams::default(),
            sizing: Sizing::Table,
            zelenin: Zelenin::default(),
            controller: ControllerKind::Compliance,
            pd: PdParams::default(),
            compliance: ComplianceParams::default(),
            adaptive: AdaptiveParams::default(),
            path: PathParams::default(),
            sim: SimParams::default(),
        }
    }

    /// The paper's level trench with the fixed set point.
    pub fn paper_fixed() -> Self {
        Scenario {
            soil: SoilParams::paper_fixed(),
            ..Self::paper_moving()
        }
    }

    /// paper-moving in two layers with a buried rock: below 12 cm the soil is
    /// 1.5× stiffer (K); a rock 5 cm long (x 0.70–0.75 m), from 10 to 40 cm
    /// deep, 100× stiffer, breaks out at a spring force of 400 N.
    pub fn layered_rock() -> Self {
        let mut sc = Self::paper_moving();
        sc.profile.layers = 1;
        sc.profile.layer[0] = crate::soil::profile::LayerParams {
            top: 0.12,
            k: [1800.0, 14550.0],
            ..crate::soil::profile::LayerParams::default()
        };
        sc.profile.rock = crate::soil::profile::RockParams {
            enabled: true,
            x_min: 0.70,
            x_max: 0.75,
            depth_top: 0.10,
            depth_bottom: 0.40,
            k_scale: 100.0,
            breakout_force: 400.0,
        };
        sc
    }

    /// Two passes into a carved surface: 7.5 cm deep, then 15 cm, each 45 s,
    /// with a 12 s transfer (lift 5 cm above ground, back, descend), moving set point.
    pub fn two_pass() -> Self {
        let mut sc = Self::paper_moving();
        sc.profile.carve = true;
        sc.path.passes = 2;
        sc.path.duration = 45.0;
        sc.path.transfer = 12.0;
        sc.path.hold = 5.0;
        sc
    }

    /// A built-in scenario by name (see [`BUILTINS`]).
    pub fn builtin(name: &str) -> Result<Self> {
        match name {
            "paper-moving" => Ok(Self::paper_moving()),
            "paper-fixed" => Ok(Self::paper_fixed()),
            "layered-rock" => Ok(Self::layered_rock()),
            "two-pass" => Ok(Self::two_pass()),
            _ => Err(Error::invalid(
                "scenario",
                name,
                &format!(
                    "a built-in name ({}) or a scenario file",
                    BUILTINS.map(|b| b.0).join(", ")
                ),
            )),
        }
    }

    /// Reads the `key = value` text format on top of `paper-moving` (or of the
    /// built-in named by a leading `base = NAME` line). `source` names the text
    /// in errors. Keys under `meta.` are provenance and are skipped.
    pub fn from_text(text: &str, source: &str) -> Result<Self> {
        let mut sc = Scenario::paper_moving();
        let mut seen: Vec<(&'static str, usize)> = Vec::new();
        let mut first_key = true;
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let perr = |message: String| Error::Parse {
                source: source.to_owned(),
                line: line_no,
                message,
            };
            let Some((k, v)) = line.split_once('=') else {
                return Err(perr(format!("expected `key = value`, found {line:?}")));
            };
            let (k, v) = (k.trim(), v.trim());
            if k.starts_with("meta.") {
                continue;
            }
            if k == "base" {
                if !first_key {
                    return Err(perr(
                        "`base = NAME` must come before every other key".into(),
                    ));
                }
                sc = Scenario::builtin(v).map_err(|e| perr(e.to_string()))?;
                first_key = false;
                continue;
            }
            first_key = false;
            let info = lookup(k).map_err(|e| perr(e.to_string()))?;
            if let Some((_, prev)) = seen.iter().find(|(s, _)| *s == info.key) {
                return Err(perr(format!(
                    "duplicate key {k:?} (first set on line {prev})"
                )));
            }
            seen.push((info.key, line_no));
            (info.get_mut)(&mut sc)
                .parse_into(v)
                .map_err(|m| perr(format!("{k} = {v:?}: {m}")))?;
        }
        Ok(sc)
    }

    /// The provenance lines (`meta.KEY = value`) of a scenario text, as (KEY, value).
    pub fn meta_of_text(text: &str) -> Vec<(String, String)> {
        text.lines()
            .filter_map(|l| {
                let l = l.split('#').next()?.trim();
                let (k, v) = l.split_once('=')?;
                let k = k.trim().strip_prefix("meta.")?;
                Some((k.to_owned(), v.trim().to_owned()))
            })
            .collect()
    }

    /// Reads a scenario file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_text(&text, &path.display().to_string())
    }

    /// Every parameter as `key = value` lines with units in comments; reads back
    /// with [`Scenario::from_text`] to an equal scenario.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let mut group = "";
        for k in KEYS.iter() {
            let g = k.key.split('.').next().unwrap_or("");
            if g != group {
                if !group.is_empty() {
                    out.push('\n');
                }
                group = g;
            }
            let v = (k.get)(self).text();
            let line = format!("{} = {}", k.key, v);
            out.push_str(&format!("{line:<44} # {} [{}]\n", k.doc, k.unit));
        }
        out
    }

    /// The value of `key` as text.
    pub fn get(&self, key: &str) -> Result<String> {
        Ok((lookup(key)?.get)(self).text())
    }

    /// The value of a numeric scalar `key`.
    pub fn get_f64(&self, key: &str) -> Result<f64> {
        let info = lookup(key)?;
        (info.get)(self)
            .number()
            .ok_or_else(|| Error::invalid(key, (info.get)(self).text(), "a numeric scalar key"))
    }

    /// Sets `key` from text (the same syntax as a scenario file).
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let info = lookup(key)?;
        (info.get_mut)(self)
            .parse_into(value.trim())
            .map_err(|m| Error::invalid(info.key, value, &m))
    }

    /// Sets a numeric scalar `key`.
    pub fn set_f64(&mut self, key: &str, value: f64) -> Result<()> {
        let info = lookup(key)?;
        (info.get_mut)(self)
            .set_number(value)
            .map_err(|m| Error::invalid(info.key, value, &m))
    }

    /// Checks every parameter against its allowed range, naming the first bad key.
    pub fn validate(&self) -> Result<()> {
        for k in KEYS.iter() {
            let f = (k.get)(self);
            if let Some(allowed) = k.rule.violated(&f.numbers()) {
                return Err(Error::invalid(k.key, f.text(), allowed));
            }
        }
        if !(1..=100).contains(&self.path.passes) {
            return Err(Error::invalid(
                "path.passes",
                self.path.passes,
                "an integer from 1 to 100",
            ));
        }
        let total = self.run_length();
        if self.sim.dt > total {
            return Err(Error::invalid(
                "sim.dt",
                self.sim.dt,
                &format!("at most the run length (path and hold) = {total} s"),
            ));
        }
        Ok(())
    }

    /// The desired path in the simulator's form.
    pub fn trench(&self) -> LevelTrench {
        let p = &self.path;
        let g = self.soil.ground_y;
        let n = p.passes.max(1);
        LevelTrench {
            start: Vector2::new(p.start_x, g - p.depth / f64::from(n)),
            end_x: p.end_x,
            duration: p.duration,
            bucket_angle: p.bucket_angle_deg.to_radians(),
            passes: n,
            final_y: g - p.depth,
            transfer: p.transfer,
            clearance_y: g + p.clearance,
        }
    }

    /// Length of the run: the moving path plus the hold, s.
    pub fn run_length(&self) -> f64 {
        self.trench().moving_time() + self.path.hold
    }

    /// Soil parameters with the sizing rule applied.
    pub fn effective_soil(&self) -> SoilParams {
        let mut s = self.soil;
        if self.sizing == Sizing::Zelenin {
            let z = Zelenin {
                width_m: s.width,
                ..self.zelenin
            };
            let h = self.path.depth;
            // Per-metre value: the spring force at S_dist equals P for the whole width.
            s.k[0] = z.spring_stiffness(h, s.s_dist(h)) / s.width;
        }
        s
    }

    /// Checks that every point of the desired path is reachable and not
    /// singular (sampled finely in time), returning the start pose.
    pub fn check_path(&self, arm: &Arm) -> Result<Vector3<f64>> {
        let path = self.trench();
        let n = 2000 * path.passes.max(1) as usize;
        let phi = path.bucket_angle;
        let phi_sc = phi.sin_cos();
        for i in 0..=n {
            let t = path.moving_time() * i as f64 / n as f64;
            let pt = path.eval(t);
            let (_, _, c2) = arm.wrist_and_elbow_cos(pt.pos[0], pt.pos[1], phi_sc);
            // Out of reach (|cos θ2| > 1), or a stretched or folded elbow
            // (|sin θ2| < 1e-6), which makes θ̇_des unbounded.
            if !(1.0 - c2 * c2 >= 1e-12) {
                return Err(Error::PathUnreachable {
                    t,
                    x: pt.pos[0],
                    y: pt.pos[1],
                    phi,
                });
            }
        }
        let start = path.eval(0.0).pos;
        arm.ik_solve(start[0], start[1], phi, phi_sc, self.path.elbow)
            .map(|s| s.angles())
            .ok_or(Error::PathUnreachable {
                t: 0.0,
                x: start[0],
                y: start[1],
                phi,
            })
    }

    /// Validates everything and assembles the simulator for `self.controller`.
    pub fn build(&self) -> Result<Simulator> {
        self.validate()?;
        let arm = Arm::try_new(self.arm)?;
        let q0 = self.check_path(&arm)?;
        let soil_p = self.effective_soil();
        let tip0 = arm.tip(&q0);
        let path = self.trench();
        let (xa, xb) = (path.start[0].min(path.end_x), path.start[0].max(path.end_x));
        let soil =
            RatchetSoil::try_with_profile(soil_p, self.profile.clone(), &tip0, xa - 1.0, xb + 1.0)?;
        let end = path.end_point();
        let q_end = arm.ik(end[0], end[1], path.bucket_angle, self.path.elbow)?;
        let poses = [q0, q_end];
        let dt = self.sim.dt;
        let act = &self.actuator;
        let stable_n = |max: u32| {
            (1..=max).find(|&n| check_plant_step(&arm, &soil, act, &poses, dt / n as f64).is_ok())
        };
        let substeps = match self.sim.substeps {
            Substeps::Fixed(n) => {
                if let Err(mode) = check_plant_step(&arm, &soil, act, &poses, dt / n as f64) {
                    return Err(Error::UnstableTimeStep {
                        h: dt / n as f64,
                        mode,
                        stable_substeps: stable_n(1_000_000).unwrap_or(u32::MAX),
                    });
                }
                n
            }
            Substeps::Auto => stable_n(100_000).ok_or_else(|| {
                Error::invalid(
                    "sim.substeps",
                    "auto",
                    "a soil-arm mode RK4 can integrate within 100000 substeps",
                )
            })?,
        };
        let h = dt / substeps as f64;
        let tm = self.actuator.motor_tau;
        if tm > 0.0 && tm < h {
            return Err(Error::invalid(
                "arm.motor_tau",
                tm,
                &format!("0 (no lag) or at least the plant step sim.dt/substeps = {h} s"),
            ));
        }
        let total = self.run_length();
        let cfg = SimConfig {
            dt,
            substeps,
            n_steps: (total / dt).round() as u64,
            path_duration: path.moving_time(),
            elbow: self.path.elbow,
            metric_tau_f: self.compliance.tau_f,
            actuator: self.actuator,
            sensor: self.sensor,
        };
        let ctrl = match self.controller {
            ControllerKind::Pd => AnyController::Pd(Pd::new(&self.pd)),
            ControllerKind::Compliance => {
                AnyController::Compliance(Compliance::new(&self.pd, &self.compliance, dt))
            }
            ControllerKind::Adaptive => AnyController::Adaptive(Adaptive::new(
                &self.pd,
                &self.adaptive,
                self.compliance.tau_f,
                dt,
            )),
            ControllerKind::External => AnyController::External(Vector3::zeros()),
        };
        Simulator::new(arm, soil, ctrl, path, cfg, q0)
    }
}

/// The allowed range of a key's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite.
    Finite,
    /// A word from a fixed set (checked when parsed).
    Choice,
}

impl Rule {
    /// `Some(description of what is allowed)` if any of `values` breaks the rule.
    pub fn violated(self, values: &[f64]) -> Option<&'static str> {
        let bad = |ok: fn(f64) -> bool| values.iter().any(|&v| !ok(v));
        match self {
            Rule::Positive if bad(|v| v.is_finite() && v > 0.0) => Some("a finite number > 0"),
            Rule::NonNegative if bad(|v| v.is_finite() && v >= 0.0) => Some("a finite number >= 0"),
            Rule::Finite if bad(f64::is_finite) => Some("a finite number"),
            _ => None,
        }
    }
}

/// A parameter value that can be read from and written to text.
pub trait Field {
    /// Parses text into the value, or says what is allowed.
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String>;
    /// The value as text (reads back with `parse_into`).
    fn text(&self) -> String;
    /// The value as a number, for numeric scalars.
    fn number(&self) -> Option<f64> {
        None
    }
    /// Sets a numeric scalar.
    fn set_number(&mut self, _v: f64) -> std::result::Result<(), String> {
        Err("a key with a single numeric value".into())
    }
    /// Every number in the value (for range checks).
    fn numbers(&self) -> Vec<f64> {
        self.number().into_iter().collect()
    }
}

fn parse_num(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("expected a finite number, found {s:?}")),
        Err(_) => Err(format!("expected a number, found {s:?}")),
    }
}

impl Field for f64 {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        *self = parse_num(s)?;
        Ok(())
    }
    fn text(&self) -> String {
        format!("{self}")
    }
    fn number(&self) -> Option<f64> {
        Some(*self)
    }
    fn set_number(&mut self, v: f64) -> std::result::Result<(), String> {
        *self = v;
        Ok(())
    }
}

impl<const N: usize> Field for [f64; N] {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != N {
            return Err(format!(
                "expected {N} comma-separated numbers, found {}",
                parts.len()
            ));
        }
        for (dst, p) in self.iter_mut().zip(parts) {
            *dst = parse_num(p)?;
        }
        Ok(())
    }
    fn text(&self) -> String {
        self.iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
    fn numbers(&self) -> Vec<f64> {
        self.to_vec()
    }
}

macro_rules! word_field {
    ($t:ty, $allowed:expr, { $($word:literal => $val:expr),+ $(,)? }) => {
        impl Field for $t {
            fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
                *self = match s.trim() {
                    $($word => $val,)+
                    _ => return Err(format!("expected {}", $allowed)),
                };
                Ok(())
            }
            fn text(&self) -> String {
                $(if *self == $val { return $word.to_string(); })+
                unreachable!()
            }
        }
    };
}

word_field!(bool, "true | false", { "true" => true, "false" => false });
word_field!(Setpoint, "fixed | moving", { "fixed" => Setpoint::Fixed, "moving" => Setpoint::Moving });
word_field!(Elbow, "up | down", { "up" => Elbow::Up, "down" => Elbow::Down });
word_field!(crate::soil::SoilModelKind, "ratchet | fee", {
    "ratchet" => crate::soil::SoilModelKind::Ratchet,
    "fee" => crate::soil::SoilModelKind::Fee,
});
word_field!(Sizing, "table | zelenin", { "table" => Sizing::Table, "zelenin" => Sizing::Zelenin });
word_field!(ControllerKind, ControllerKind::CHOICES, {
    "pd" => ControllerKind::Pd,
    "compliance" => ControllerKind::Compliance,
    "adaptive" => ControllerKind::Adaptive,
    "external" => ControllerKind::External,
});

impl Field for u32 {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        *self = s
            .trim()
            .parse()
            .map_err(|_| format!("expected a small non-negative integer, found {s:?}"))?;
        Ok(())
    }
    fn text(&self) -> String {
        self.to_string()
    }
    fn number(&self) -> Option<f64> {
        Some(f64::from(*self))
    }
    fn set_number(&mut self, v: f64) -> std::result::Result<(), String> {
        if v.fract() == 0.0 && (0.0..=4e9).contains(&v) {
            *self = v as u32;
            Ok(())
        } else {
            Err("a non-negative integer".into())
        }
    }
}

impl Field for Vec<f64> {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        let s = s.trim();
        *self = if s.is_empty() || s == "flat" {
            Vec::new()
        } else {
            s.split(',')
                .map(parse_num)
                .collect::<std::result::Result<_, _>>()?
        };
        Ok(())
    }
    fn text(&self) -> String {
        if self.is_empty() {
            "flat".into()
        } else {
            self.iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    }
    fn numbers(&self) -> Vec<f64> {
        self.clone()
    }
}

impl Field for u64 {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        *self = s
            .trim()
            .parse()
            .map_err(|_| format!("expected an integer 0..2^64, found {s:?}"))?;
        Ok(())
    }
    fn text(&self) -> String {
        self.to_string()
    }
    fn number(&self) -> Option<f64> {
        Some(*self as f64)
    }
    fn set_number(&mut self, v: f64) -> std::result::Result<(), String> {
        if (0.0..1.8e19).contains(&v) {
            *self = v as u64;
            Ok(())
        } else {
            Err("an integer 0..2^64".into())
        }
    }
}

impl Field for Substeps {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        let s = s.trim();
        *self = if s == "auto" {
            Substeps::Auto
        } else {
            match s.parse::<u32>() {
                Ok(n) if n >= 1 => Substeps::Fixed(n),
                _ => return Err("an integer >= 1, or auto".into()),
            }
        };
        Ok(())
    }
    fn text(&self) -> String {
        match self {
            Substeps::Fixed(n) => n.to_string(),
            Substeps::Auto => "auto".into(),
        }
    }
}

/// One scenario key: its name, unit, meaning, allowed range and accessors.
pub struct KeyInfo {
    /// Dotted key, e.g. `soil.k_x`.
    pub key: &'static str,
    /// Unit (or the allowed words).
    pub unit: &'static str,
    /// One line on what it is.
    pub doc: &'static str,
    /// Allowed range.
    pub rule: Rule,
    get: fn(&Scenario) -> &dyn Field,
    get_mut: fn(&mut Scenario) -> &mut dyn Field,
}

impl std::fmt::Debug for KeyInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeyInfo").field("key", &self.key).finish()
    }
}

macro_rules! keys {
    ($( $key:literal, $unit:literal, $rule:ident, $doc:literal => { $($path:tt)+ } )+) => {
        /// Every scenario key, in the order `excav scenario show` prints them.
        pub static KEYS: &[KeyInfo] = &[
            $(KeyInfo {
                key: $key,
                unit: $unit,
                doc: $doc,
                rule: Rule::$rule,
                get: |s| &s.$($path)+,
                get_mut: |s| &mut s.$($path)+,
            },)+
        ];
    };
}

keys! {
    "arm.link_mass", "kg", Positive, "link masses: boom, stick, bucket (Table 2)" => { arm.link_mass }
    "arm.link_length", "m", Positive, "link lengths: boom, stick, bucket to tip (Table 2)" => { arm.link_length }
    "arm.joint_mass", "kg", NonNegative, "joint point masses: shoulder (base), elbow, wrist (Table 2)" => { arm.joint_mass }
    "arm.gravity", "m/s^2", NonNegative, "gravitational acceleration along -y" => { arm.gravity }
    "arm.torque_limit", "N m", NonNegative, "joint torque limits (0 = unlimited)" => { actuator.torque_limit }
    "arm.viscous_friction", "N m s/rad", NonNegative, "viscous joint friction b" => { actuator.viscous }
    "arm.coulomb_friction", "N m", NonNegative, "Coulomb joint friction c (regularised c tanh(qd/omega_s))" => { actuator.coulomb }
    "arm.coulomb_speed", "rad/s", Positive, "velocity scale omega_s of the Coulomb friction" => { actuator.coulomb_speed }
    "arm.motor_tau", "s", NonNegative, "first-order motor lag time constant (0 = none, as in the paper)" => { actuator.motor_tau }
    "sensor.noise_std_x", "N", NonNegative, "force sensor Gaussian noise std along x" => { sensor.noise_std[0] }
    "sensor.noise_std_y", "N", NonNegative, "force sensor Gaussian noise std along y" => { sensor.noise_std[1] }
    "sensor.bias_x", "N", Finite, "force sensor bias along x" => { sensor.bias[0] }
    "sensor.bias_y", "N", Finite, "force sensor bias along y" => { sensor.bias[1] }
    "sensor.bandwidth_hz", "Hz", NonNegative, "force sensor first-order bandwidth (0 = unfiltered)" => { sensor.bandwidth_hz }
    "sensor.rate_hz", "Hz", NonNegative, "force sensor sample rate, zero-order hold (0 = every control step)" => { sensor.rate_hz }
    "sensor.seed", "integer", Choice, "seed of the sensor noise (Philox4x32-10)" => { sensor.seed }
    "soil.k_x", "N/m per m width", NonNegative, "spring stiffness K along x (Table 3)" => { soil.k[0] }
    "soil.k_y", "N/m per m width", NonNegative, "spring stiffness K along y (Table 3)" => { soil.k[1] }
    "soil.b_x", "N s/m per m width", NonNegative, "damping B along x (Table 3)" => { soil.b[0] }
    "soil.b_y", "N s/m per m width", NonNegative, "damping B along y (Table 3)" => { soil.b[1] }
    "soil.m_x", "kg per m width", NonNegative, "carried soil mass M along x (Table 3)" => { soil.m[0] }
    "soil.m_y", "kg per m width", NonNegative, "carried soil mass M along y (Table 3)" => { soil.m[1] }
    "soil.width", "m", Positive, "bucket width multiplying the per-metre K, B, M" => { soil.width }
    "soil.setpoint", "fixed | moving", Choice, "spring set-point rule (Eq. 5)" => { soil.setpoint }
    "soil.s_dist_slope", "m/m", NonNegative, "failure distance S_dist = slope*h + offset (Eq. 6)" => { soil.s_dist_slope }
    "soil.s_dist_offset", "m", Positive, "failure distance offset (Eq. 6)" => { soil.s_dist_offset }
    "soil.ground_y", "m", Finite, "height of the ground surface" => { soil.ground_y }
    "soil.layers", "0 | 1 | 2", NonNegative, "number of depth layers in use" => { profile.layers }
    "soil.layer1.top", "m", NonNegative, "depth below the original surface where layer 1 starts" => { profile.layer[0].top }
    "soil.layer1.k_x", "N/m per m width", NonNegative, "layer 1 stiffness K along x" => { profile.layer[0].k[0] }
    "soil.layer1.k_y", "N/m per m width", NonNegative, "layer 1 stiffness K along y" => { profile.layer[0].k[1] }
    "soil.layer1.b_x", "N s/m per m width", NonNegative, "layer 1 damping B along x" => { profile.layer[0].b[0] }
    "soil.layer1.b_y", "N s/m per m width", NonNegative, "layer 1 damping B along y" => { profile.layer[0].b[1] }
    "soil.layer1.m_x", "kg per m width", NonNegative, "layer 1 carried mass M along x" => { profile.layer[0].m[0] }
    "soil.layer1.m_y", "kg per m width", NonNegative, "layer 1 carried mass M along y" => { profile.layer[0].m[1] }
    "soil.layer1.s_dist_slope", "m/m", NonNegative, "layer 1 S_dist slope (Eq. 6)" => { profile.layer[0].s_dist_slope }
    "soil.layer1.s_dist_offset", "m", Positive, "layer 1 S_dist offset (Eq. 6)" => { profile.layer[0].s_dist_offset }
    "soil.layer2.top", "m", NonNegative, "depth below the original surface where layer 2 starts" => { profile.layer[1].top }
    "soil.layer2.k_x", "N/m per m width", NonNegative, "layer 2 stiffness K along x" => { profile.layer[1].k[0] }
    "soil.layer2.k_y", "N/m per m width", NonNegative, "layer 2 stiffness K along y" => { profile.layer[1].k[1] }
    "soil.layer2.b_x", "N s/m per m width", NonNegative, "layer 2 damping B along x" => { profile.layer[1].b[0] }
    "soil.layer2.b_y", "N s/m per m width", NonNegative, "layer 2 damping B along y" => { profile.layer[1].b[1] }
    "soil.layer2.m_x", "kg per m width", NonNegative, "layer 2 carried mass M along x" => { profile.layer[1].m[0] }
    "soil.layer2.m_y", "kg per m width", NonNegative, "layer 2 carried mass M along y" => { profile.layer[1].m[1] }
    "soil.layer2.s_dist_slope", "m/m", NonNegative, "layer 2 S_dist slope (Eq. 6)" => { profile.layer[1].s_dist_slope }
    "soil.layer2.s_dist_offset", "m", Positive, "layer 2 S_dist offset (Eq. 6)" => { profile.layer[1].s_dist_offset }
    "soil.rock", "true | false", Choice, "a buried rock" => { profile.rock.enabled }
    "soil.rock.x_min", "m", Finite, "rock left edge" => { profile.rock.x_min }
    "soil.rock.x_max", "m", Finite, "rock right edge" => { profile.rock.x_max }
    "soil.rock.depth_top", "m", Finite, "rock top, depth below the original surface" => { profile.rock.depth_top }
    "soil.rock.depth_bottom", "m", Finite, "rock bottom, depth below the original surface" => { profile.rock.depth_bottom }
    "soil.rock.k_scale", "-", Positive, "stiffness multiplier inside the rock" => { profile.rock.k_scale }
    "soil.rock.breakout_force", "N", NonNegative, "spring force along x that breaks the rock out (0 = impassable)" => { profile.rock.breakout_force }
    "soil.field.std", "-", NonNegative, "std of the random stiffness multiplier along x (0 = none)" => { profile.field.std }
    "soil.field.length", "m", Positive, "correlation length of the random field" => { profile.field.length }
    "soil.field.seed", "integer", Choice, "seed of the random field (Philox4x32-10)" => { profile.field.seed }
    "soil.surface", "x1, y1, x2, y2, ... | flat", Finite, "ground surface points (m); flat = soil.ground_y everywhere" => { profile.surface }
    "soil.carve", "true | false", Choice, "the bucket carves the surface (a later pass digs the trench an earlier one made)" => { profile.carve }
    "soil.model", "ratchet | fee", Choice, "soil force law: the ratchet spring (Eq. 4) or the earthmoving equation" => { profile.model }
    "soil.fee.width", "m", Positive, "FEE blade width w" => { profile.fee.width_m }
    "soil.fee.rake_angle_deg", "deg", Positive, "FEE rake angle of the blade from the horizontal" => { profile.fee.rake_angle_deg }
    "soil.fee.density", "kg/m^3", Positive, "FEE soil bulk density" => { profile.fee.density_kg_m3 }
    "soil.fee.gravity", "m/s^2", Positive, "FEE gravity for the soil weight" => { profile.fee.gravity_m_s2 }
    "soil.fee.cohesion", "Pa", NonNegative, "FEE soil cohesion c" => { profile.fee.cohesion_pa }
    "soil.fee.adhesion", "Pa", NonNegative, "FEE soil-tool adhesion c_a" => { profile.fee.adhesion_pa }
    "soil.fee.surcharge", "Pa", NonNegative, "FEE surcharge q on the soil surface" => { profile.fee.surcharge_pa }
    "soil.fee.friction_angle_deg", "deg", NonNegative, "FEE internal friction angle phi" => { profile.fee.friction_angle_deg }
    "soil.fee.tool_friction_angle_deg", "deg", NonNegative, "FEE soil-tool friction angle delta" => { profile.fee.tool_friction_angle_deg }
    "soil.sizing", "table | zelenin", Choice, "K_x as given, or sized to Zelenin's P at S_dist (Eqs. 2-3)" => { sizing }
    "soil.zelenin.blows", "blows", Positive, "Zelenin compactness C (blows of the tester)" => { zelenin.blows }
    "soil.zelenin.tool_angle_deg", "deg", NonNegative, "Zelenin tool angle alpha" => { zelenin.tool_angle_deg }
    "soil.zelenin.plate_thickness_cm", "cm", NonNegative, "Zelenin plate thickness s" => { zelenin.plate_thickness_cm }
    "soil.zelenin.nu_mu", "-", Positive, "Zelenin teeth coefficient nu*mu (1: no teeth)" => { zelenin.nu_mu }
    "control.controller", "pd | compliance | adaptive | external", Choice, "controller closing the loop" => { controller }
    "control.pd.kp", "N m/rad", NonNegative, "PD proportional gains Kp (Eq. 8)" => { pd.kp }
    "control.pd.kd", "N m s/rad", NonNegative, "PD derivative gains Kd (Eq. 8)" => { pd.kd }
    "control.pd.gravity_comp", "true | false", Choice, "add G(q) to the PD torque" => { pd.gravity_comp }
    "control.compliance.alpha_x", "Table 1 unit (m s/N x gain_scale)", NonNegative, "force-rate gain alpha along x (Eq. 11)" => { compliance.alpha[0] }
    "control.compliance.alpha_y", "Table 1 unit (m s/N x gain_scale)", NonNegative, "force-rate gain alpha along y (Eq. 11)" => { compliance.alpha[1] }
    "control.compliance.beta0_x", "Table 1 unit (m/N x gain_scale)", NonNegative, "beta0 along x (Eq. 13)" => { compliance.beta0[0] }
    "control.compliance.beta0_y", "Table 1 unit (m/N x gain_scale)", NonNegative, "beta0 along y (Eq. 13)" => { compliance.beta0[1] }
    "control.compliance.beta1_x", "Table 1 unit (m/N x gain_scale)", NonNegative, "beta1 along x (Eq. 13)" => { compliance.beta1[0] }
    "control.compliance.beta1_y", "Table 1 unit (m/N x gain_scale)", NonNegative, "beta1 along y (Eq. 13)" => { compliance.beta1[1] }
    "control.compliance.beta2_x", "1/N", NonNegative, "beta2 along x (Eq. 13)" => { compliance.beta2[0] }
    "control.compliance.beta2_y", "1/N", NonNegative, "beta2 along y (Eq. 13)" => { compliance.beta2[1] }
    "control.compliance.gain_scale", "m per Table 1 unit", Positive, "reading of Table 1's alpha, beta0, beta1: 0.001 = mm" => { compliance.gain_scale }
    "control.compliance.tau_f", "s", Positive, "force filter time constant (Eq. 11)" => { compliance.tau_f }
    "control.adaptive.c_d_x", "m/N", NonNegative, "target compliance C_d along x (Delta x = C_d F_hat)" => { adaptive.c_d[0] }
    "control.adaptive.c_d_y", "m/N", NonNegative, "target compliance C_d along y" => { adaptive.c_d[1] }
    "control.adaptive.w_p", "-", NonNegative, "weight of e in q = w_p e + w_v de/dt" => { adaptive.w_p }
    "control.adaptive.w_v", "s", NonNegative, "weight of de/dt in q" => { adaptive.w_v }
    "control.adaptive.delta1", "1/s", NonNegative, "integral gain of d" => { adaptive.delta1 }
    "control.adaptive.delta2", "-", NonNegative, "proportional gain of d" => { adaptive.delta2 }
    "control.adaptive.a1", "1/(m^2 s)", NonNegative, "integral adaptation gain of k_p" => { adaptive.a1 }
    "control.adaptive.a2", "1/m^2", NonNegative, "proportional adaptation gain of k_p" => { adaptive.a2 }
    "control.adaptive.b1", "1/m^2", NonNegative, "integral adaptation gain of k_v" => { adaptive.b1 }
    "control.adaptive.b2", "s/m^2", NonNegative, "proportional adaptation gain of k_v" => { adaptive.b2 }
    "control.adaptive.d0", "m", Finite, "initial d" => { adaptive.d0 }
    "control.adaptive.kp0", "-", NonNegative, "initial k_p" => { adaptive.kp0 }
    "control.adaptive.kv0", "s", NonNegative, "initial k_v" => { adaptive.kv0 }
    "control.adaptive.leak", "1/s", NonNegative, "leakage (sigma-modification) of the adaptation integrals" => { adaptive.leak }
    "control.adaptive.kp_max", "-", NonNegative, "upper bound of k_p" => { adaptive.kp_max }
    "control.adaptive.kv_max", "s", NonNegative, "upper bound of k_v" => { adaptive.kv_max }
    "control.adaptive.xf_max", "m", Positive, "bound on |x_f| and |d|" => { adaptive.xf_max }
    "control.adaptive.f_min", "N", Positive, "force below which the adaptive error fades out (free space = PD)" => { adaptive.f_min }
    "control.adaptive.adapt", "true | false", Choice, "adapt d, k_p, k_v (false: fixed d0, kp0, kv0)" => { adaptive.adapt }
    "path.start_x", "m", Finite, "tip x at the start of the trench" => { path.start_x }
    "path.end_x", "m", Finite, "tip x at the end of the trench" => { path.end_x }
    "path.depth", "m", Finite, "trench depth below soil.ground_y" => { path.depth }
    "path.duration", "s", Positive, "moving phase (minimum-jerk law); the path phase of the metrics" => { path.duration }
    "path.hold", "s", NonNegative, "hold at the end point after the moving phase" => { path.hold }
    "path.bucket_angle_deg", "deg", Finite, "bucket absolute angle along the path" => { path.bucket_angle_deg }
    "path.elbow", "up | down", Choice, "inverse-kinematics branch" => { path.elbow }
    "path.passes", "integer >= 1", NonNegative, "passes at increasing depth, the last at path.depth" => { path.passes }
    "path.transfer", "s", NonNegative, "transfer between passes: lift, move back, descend" => { path.transfer }
    "path.clearance", "m", Finite, "height of the transfers above soil.ground_y" => { path.clearance }
    "sim.dt", "s", Positive, "control period" => { sim.dt }
    "sim.substeps", "integer >= 1 | auto", Choice, "plant RK4 substeps per control period" => { sim.substeps }
}

/// Finds a key, or fails with the nearest known key as a suggestion.
pub fn lookup(key: &str) -> Result<&'static KeyInfo> {
    if let Some(k) = KEYS.iter().find(|k| k.key == key) {
        return Ok(k);
    }
    let best = KEYS
        .iter()
        .map(|k| (levenshtein(key, k.key), k.key))
        .min()
        .filter(|(d, _)| *d <= (key.len() / 2).max(3))
        .map(|(_, k)| k.to_owned());
    Err(Error::UnknownKey {
        key: key.to_owned(),
        suggestion: best,
    })
}

/// Edit distance between two strings (for key suggestions).
pub fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trip_is_exact() {
        let mut sc = Scenario::paper_fixed();
        sc.soil.k[0] = 1234.5678901234567;
        sc.sim.substeps = Substeps::Auto;
        let back = Scenario::from_text(&sc.to_text(), "t").unwrap();
        assert_eq!(back, sc);
    }

    #[test]
    fn unknown_key_suggests_nearest() {
        match lookup("soil.kx") {
            Err(Error::UnknownKey { suggestion, .. }) => {
                assert_eq!(suggestion.as_deref(), Some("soil.k_x"))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn duplicate_and_bad_number_name_the_line() {
        let e = Scenario::from_text("soil.k_x = 1\n\nsoil.k_x = 2\n", "f").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 3, .. }), "{e}");
        let e = Scenario::from_text("# c\nsim.dt = 1e-3x\n", "f").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");
        assert!(e.to_string().contains("sim.dt"));
    }
}
