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
    LevelTrench, Path, Pd, PdParams, Waypoints,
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

/// What the desired path is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathKind {
    /// The level trench of `path.start_x` … `path.clearance`; the default.
    Trench,
    /// Through `path.waypoints`, stopping at each (minimum-jerk segments).
    Waypoints,
    /// Through the points of the CSV `path.file`, passing each.
    File,
}

/// The points of a waypoint path as given: t s, x m, y m, φ deg, four
/// numbers a point (empty: none).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointList(pub Vec<f64>);

/// The desired path (a level trench, or waypoints, or a file) and its timing.
#[derive(Debug, Clone, PartialEq)]
pub struct PathParams {
    /// Kind of path; default trench (the keys below up to `clearance` are the trench's).
    pub kind: PathKind,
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
    /// The waypoints of kind `waypoints`.
    pub waypoints: PointList,
    /// The CSV of kind `file` (read from a scenario file: relative to it).
    pub file: String,
    /// Added to every x of a waypoint or file path, m; default 0.
    pub offset_x: f64,
    /// Added to every y of a waypoint or file path, m; default 0.
    pub offset_y: f64,
    /// Multiplies every time of a waypoint or file path; default 1.
    pub time_scale: f64,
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
            kind: PathKind::Trench,
            waypoints: PointList::default(),
            file: String::new(),
            offset_x: 0.0,
            offset_y: 0.0,
            time_scale: 1.0,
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
pub const BUILTINS: [(&str, &str); 5] = [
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
    (
        "dig-cycle",
        "a full dig cycle on waypoints: penetrate at an angle, drag, curl the bucket 90 deg, lift out",
    ),
];

/// The largest scenario text read from a file or stream, bytes (1 MiB: every
/// key of `excav scenario show` takes about 12 KiB; the rest leaves room for a
/// long `soil.surface`).
pub const MAX_TEXT_BYTES: u64 = 1 << 20;

/// The most plant (RK4) steps a run may take in all: control steps (run
/// length / `sim.dt`) × substeps. At the 0.1–1 µs a plant step costs, 10^10
/// steps are one to three hours on one core: the ceiling of a run that ends
/// in a sitting (the paper's dig takes 7·10^4).
pub const MAX_PLANT_STEPS: f64 = 1e10;

/// The most plant substeps per control period, fixed or found by `auto`.
pub const MAX_SUBSTEPS: u32 = 100_000;

/// The fastest desired joint rate a waypoint or file path may ask for, rad/s.
pub const MAX_DESIRED_JOINT_RATE: f64 = 10.0;

/// The largest change of a desired joint angle between two samples of a
/// waypoint or file path's check, rad (45°): more is a jump between
/// inverse-kinematics branches.
pub const MAX_IK_JUMP: f64 = std::f64::consts::FRAC_PI_4;

/// The longest trench, |`path.start_x` − `path.end_x`|, m: the soil is
/// tabulated every 1 mm over the trench ± 1 m (a few arrays of 8-byte
/// values), so 1000 m keeps it near 30 MB.
pub const MAX_TRENCH_M: f64 = 1000.0;

/// Of several keys that together break a bound, the one whose value is
/// farthest (in ratio) from paper-moving's: the key the user most likely set.
fn culprit(candidates: &[(&'static str, f64, f64)]) -> &'static str {
    let far = |v: f64, d: f64| {
        let (v, d) = (v.abs(), d.abs());
        if !v.is_finite() {
            f64::INFINITY
        } else if v == 0.0 || d == 0.0 {
            if v == d { 0.0 } else { 1e3 }
        } else {
            (v / d).ln().abs()
        }
    };
    candidates
        .iter()
        .map(|&(k, v, d)| (k, far(v, d)))
        .fold(("", -1.0), |best, c| if c.1 > best.1 { c } else { best })
        .0
}

/// `x` rounded toward zero to 3 significant digits (a suggested limit that
/// stays within the bound once printed).
fn round_down(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let x = x * (1.0 - 1e-9);
    let e = 10f64.powi(x.log10().floor() as i32 - 2);
    let r = (x / e).floor() * e;
    // The product can land a hair above x: step down once more if so.
    if r > x { r - e } else { r }
}

/// `x` rounded away from zero to 3 significant digits.
fn round_up(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let x = x * (1.0 + 1e-9);
    let e = 10f64.powi(x.log10().floor() as i32 - 2);
    let r = (x / e).ceil() * e;
    if r < x { r + e } else { r }
}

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

    /// A full dig cycle through five waypoints (docs/paths.md), moving set
    /// point: from rest above the ground, penetrate at an angle to 12 cm
    /// deep (8 s), drag 35 cm towards the base (30 s), curl the bucket from
    /// −115° to −205° while the tip rises 10 cm (10 s), lift out (8 s), hold
    /// 4 s; the substeps found by `auto` (9).
    pub fn dig_cycle() -> Self {
        let mut sc = Self::paper_moving();
        sc.path.kind = PathKind::Waypoints;
        sc.path.waypoints = PointList(vec![
            0.0, 1.20, 0.08, -100.0, //
            8.0, 1.05, -0.12, -115.0, //
            38.0, 0.70, -0.12, -115.0, //
            48.0, 0.60, -0.02, -205.0, //
            56.0, 0.60, 0.25, -205.0,
        ]);
        sc.path.hold = 4.0;
        // The curled bucket's tip is light along y (down to about 0.2 kg
        // against the soil's B and K): 1 ms plant steps are not stable there.
        sc.sim.substeps = Substeps::Auto;
        sc
    }

    /// A built-in scenario by name (see [`BUILTINS`]).
    pub fn builtin(name: &str) -> Result<Self> {
        match name {
            "paper-moving" => Ok(Self::paper_moving()),
            "paper-fixed" => Ok(Self::paper_fixed()),
            "layered-rock" => Ok(Self::layered_rock()),
            "two-pass" => Ok(Self::two_pass()),
            "dig-cycle" => Ok(Self::dig_cycle()),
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
    ///
    /// A leading UTF-8 byte-order mark is skipped; a text with no line but
    /// blanks, comments and `meta.*` is an error (an empty file is a
    /// mistake, not paper-moving).
    pub fn from_text(text: &str, source: &str) -> Result<Self> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut sc = Scenario::paper_moving();
        let mut seen: Vec<(&'static str, usize)> = Vec::new();
        let mut first_key = true;
        let mut any_line = false;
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
                return Err(perr(format!(
                    "expected `key = value`, found {:?}",
                    crate::error::cut(line)
                )));
            };
            let (k, v) = (k.trim(), v.trim());
            if k.starts_with("meta.") {
                continue;
            }
            any_line = true;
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
                .map_err(|m| perr(format!("{k} = {:?}: {m}", crate::error::cut(v))))?;
        }
        if !any_line {
            return Err(Error::Parse {
                source: source.to_owned(),
                line: 1,
                message: "the scenario is empty: it has no `key = value` line besides comments \
                          and `meta.*` (`excav scenario show paper-moving` prints one to start from)"
                    .into(),
            });
        }
        Ok(sc)
    }

    /// Reads a scenario text from a file or stream: at most
    /// [`MAX_TEXT_BYTES`] (a larger or endless one is an error naming
    /// `source` and the cap), UTF-8, a leading byte-order mark skipped.
    pub fn read_text(reader: impl std::io::Read, source: &str) -> Result<String> {
        use std::io::Read;
        let io = |message: String| Error::Io {
            path: source.to_owned(),
            message,
        };
        let mut bytes = Vec::new();
        reader
            .take(MAX_TEXT_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| io(e.to_string()))?;
        if bytes.len() as u64 > MAX_TEXT_BYTES {
            return Err(io(format!(
                "larger than the {MAX_TEXT_BYTES} bytes (1 MiB) a scenario may have"
            )));
        }
        let body = bytes.strip_prefix(b"\xef\xbb\xbf").unwrap_or(&bytes);
        match std::str::from_utf8(body) {
            Ok(t) => Ok(t.to_owned()),
            Err(e) => {
                let at = e.valid_up_to();
                let line = 1 + body[..at].iter().filter(|&&b| b == b'\n').count();
                Err(Error::Parse {
                    source: source.to_owned(),
                    line,
                    message: format!("not UTF-8 text (invalid byte at offset {at})"),
                })
            }
        }
    }

    /// The provenance lines (`meta.KEY = value`) of a scenario text, as (KEY, value).
    pub fn meta_of_text(text: &str) -> Vec<(String, String)> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        text.lines()
            .filter_map(|l| {
                let l = l.split('#').next()?.trim();
                let (k, v) = l.split_once('=')?;
                let k = k.trim().strip_prefix("meta.")?;
                Some((k.to_owned(), v.trim().to_owned()))
            })
            .collect()
    }

    /// Reads a scenario file (capped at [`MAX_TEXT_BYTES`], see [`Scenario::read_text`]).
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let name = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| Error::Io {
            path: name.clone(),
            message: e.to_string(),
        })?;
        let text = Self::read_text(file, &name)?;
        let mut sc = Self::from_text(&text, &name)?;
        sc.resolve_files(path);
        Ok(sc)
    }

    /// Makes the files this scenario names (`path.file`) relative to the
    /// scenario file at `scenario_file`, as read from it: a relative name
    /// becomes that file's directory joined with it, made absolute (so the
    /// scenario's text, written elsewhere, still finds it).
    pub fn resolve_files(&mut self, scenario_file: &std::path::Path) {
        let f = std::path::Path::new(&self.path.file);
        if !self.path.file.is_empty() && f.is_relative() {
            let dir = scenario_file.parent().unwrap_or(std::path::Path::new(""));
            let joined = dir.join(f);
            self.path.file = std::path::absolute(&joined)
                .unwrap_or(joined)
                .display()
                .to_string();
        }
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

    /// Checks the scenario as a run would: every parameter against its
    /// allowed range, the resource bounds ([`MAX_PLANT_STEPS`],
    /// [`MAX_SUBSTEPS`], [`MAX_TRENCH_M`]), the path's reach and the plant
    /// step's stability. It is [`Scenario::build`] without keeping the
    /// simulator, so whatever `build` (and so `excav run`, Python's
    /// `simulate`) rejects, this rejects with the same error.
    pub fn validate(&self) -> Result<()> {
        self.build().map(drop)
    }

    /// The cheap first stage of [`Scenario::validate`]: ranges, pairs and
    /// resource bounds, each error naming the key the user set.
    fn check_ranges(&self) -> Result<()> {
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
        if self.profile.layers > 2 {
            return Err(Error::invalid(
                "soil.layers",
                self.profile.layers,
                "0, 1 or 2",
            ));
        }
        let d = Scenario::paper_moving();
        self.check_path_kind()?;
        let span = (self.path.start_x - self.path.end_x).abs();
        if !(span <= MAX_TRENCH_M) {
            let key = culprit(&[
                ("path.start_x", self.path.start_x, d.path.start_x),
                ("path.end_x", self.path.end_x, d.path.end_x),
            ]);
            let v = if key == "path.start_x" {
                self.path.start_x
            } else {
                self.path.end_x
            };
            return Err(Error::invalid(
                key,
                v,
                &format!(
                    "a trench at most {MAX_TRENCH_M} m long (|path.start_x - path.end_x|; \
                     the soil is tabulated every 1 mm along it)"
                ),
            ));
        }
        let r = &self.profile.rock;
        let rd = crate::soil::profile::RockParams::default();
        if r.enabled && !(r.x_max > r.x_min) {
            let (key, v, other, ov) = if r.x_max != rd.x_max && r.x_min == rd.x_min {
                (
                    "soil.rock.x_max",
                    r.x_max,
                    "greater than soil.rock.x_min",
                    r.x_min,
                )
            } else {
                (
                    "soil.rock.x_min",
                    r.x_min,
                    "less than soil.rock.x_max",
                    r.x_max,
                )
            };
            return Err(Error::invalid(key, v, &format!("{other} = {ov} m")));
        }
        if r.enabled && !(r.depth_bottom > r.depth_top) {
            let (key, v, other, ov) =
                if r.depth_bottom != rd.depth_bottom && r.depth_top == rd.depth_top {
                    (
                        "soil.rock.depth_bottom",
                        r.depth_bottom,
                        "greater than soil.rock.depth_top",
                        r.depth_top,
                    )
                } else {
                    (
                        "soil.rock.depth_top",
                        r.depth_top,
                        "less than soil.rock.depth_bottom",
                        r.depth_bottom,
                    )
                };
            return Err(Error::invalid(key, v, &format!("{other} = {ov} m")));
        }
        if self.sizing == Sizing::Zelenin {
            let k = self.effective_soil().k[0];
            if !(k.is_finite() && k >= 0.0) {
                let (z, dz) = (&self.zelenin, &d.zelenin);
                let key = culprit(&[
                    ("soil.zelenin.blows", z.blows, dz.blows),
                    (
                        "soil.zelenin.tool_angle_deg",
                        z.tool_angle_deg,
                        dz.tool_angle_deg,
                    ),
                    (
                        "soil.zelenin.plate_thickness_cm",
                        z.plate_thickness_cm,
                        dz.plate_thickness_cm,
                    ),
                    ("soil.zelenin.nu_mu", z.nu_mu, dz.nu_mu),
                    ("soil.width", self.soil.width, d.soil.width),
                    ("path.depth", self.path.depth, d.path.depth),
                ]);
                let v = self.get(key).unwrap_or_default();
                return Err(Error::invalid(
                    key,
                    v,
                    &format!(
                        "a value for which soil.sizing = zelenin gives a finite K_x >= 0 \
                         (this gives {k})"
                    ),
                ));
            }
        }
        self.check_work()
    }

    /// The run-length and work bounds: a finite run of at most
    /// [`MAX_PLANT_STEPS`] plant steps, at most [`MAX_SUBSTEPS`] substeps.
    fn check_work(&self) -> Result<()> {
        if let Substeps::Fixed(n) = self.sim.substeps
            && n > MAX_SUBSTEPS
        {
            return Err(Error::invalid(
                "sim.substeps",
                n,
                &format!("an integer from 1 to {MAX_SUBSTEPS}, or auto"),
            ));
        }
        let p = &self.path;
        let d = Scenario::paper_moving();
        let total = self.run_length();
        let dt = self.sim.dt;
        let sub = match self.sim.substeps {
            Substeps::Fixed(n) => f64::from(n),
            Substeps::Auto => 1.0,
        };
        let steps = total / dt;
        if total.is_finite() && steps.is_finite() && steps * sub <= MAX_PLANT_STEPS {
            if dt > total {
                return Err(Error::invalid(
                    "sim.dt",
                    dt,
                    &format!("at most the run length (path and hold) = {total} s"),
                ));
            }
            return Ok(());
        }
        let n = f64::from(p.passes);
        let moving = total - p.hold;
        let shape = match p.kind {
            PathKind::Trench => "path.duration",
            _ if p.time_scale != 1.0 => "path.time_scale",
            PathKind::Waypoints => "path.waypoints",
            PathKind::File => "path.file",
        };
        let shaped = if p.kind == PathKind::Trench {
            p.duration * n
        } else {
            moving
        };
        let mut cands = vec![
            ("sim.dt", 1.0 / dt, 1.0 / d.sim.dt),
            (shape, shaped, d.path.duration),
            ("path.hold", p.hold, d.path.hold),
            ("sim.substeps", sub, 1.0),
        ];
        if p.passes > 1 && p.kind == PathKind::Trench {
            cands.push(("path.transfer", p.transfer * (n - 1.0), d.path.transfer));
        }
        let key = culprit(&cands);
        // The largest run length the bound allows at this dt and substeps.
        let t_max = MAX_PLANT_STEPS * dt / sub;
        let limit = match key {
            "sim.dt" => Some(format!(">= {} s", round_up(total * sub / MAX_PLANT_STEPS))),
            "sim.substeps" => {
                let m = (MAX_PLANT_STEPS / steps).floor();
                (m >= 1.0).then(|| format!("at most {m}"))
            }
            "path.duration" => {
                let rest = p.hold + (n - 1.0) * p.transfer;
                let v = round_down((t_max - rest) / n);
                (v > 0.0).then(|| format!("at most {v} s"))
            }
            "path.hold" => {
                let v = round_down(t_max - moving);
                (v >= 0.0).then(|| format!("at most {v} s"))
            }
            "path.time_scale" => {
                let v = round_down(p.time_scale * (t_max - p.hold) / moving);
                (v > 0.0).then(|| format!("at most {v}"))
            }
            "path.waypoints" | "path.file" => None,
            _ => {
                let v = round_down((t_max - n * p.duration - p.hold) / (n - 1.0));
                (v >= 0.0).then(|| format!("at most {v} s"))
            }
        };
        let value = self.get(key).unwrap_or_default();
        Err(Error::invalid(
            key,
            value,
            &format!(
                "a run of at most {MAX_PLANT_STEPS:e} plant steps (run length {total:e} s / \
                 sim.dt {dt:e} s x sim.substeps {sub}){}",
                match limit {
                    Some(l) => format!(": {key} {l} here"),
                    None => String::new(),
                }
            ),
        ))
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

    /// The desired path in the simulator's form, of any kind (a path file
    /// is read once per process, [`crate::path_file::load`]).
    pub fn desired_path(&self) -> Result<Path> {
        let p = &self.path;
        let moved = |points| Path::Waypoints {
            points,
            offset: Vector2::new(p.offset_x, p.offset_y),
            time_scale: p.time_scale,
        };
        match p.kind {
            PathKind::Trench => Ok(Path::Trench(self.trench())),
            PathKind::Waypoints => {
                let pts = self.waypoint_points()?;
                let w = Waypoints::stopping(&pts).ok_or_else(|| {
                    Error::invalid(
                        "path.waypoints",
                        p.waypoints.text(),
                        "at least 2 points with times rising strictly",
                    )
                })?;
                Ok(moved(std::sync::Arc::new(w)))
            }
            PathKind::File => {
                if p.file.is_empty() {
                    return Err(Error::invalid(
                        "path.file",
                        "none",
                        "the CSV of the path (t, x, y, phi_deg) with path.kind = file",
                    ));
                }
                Ok(moved(crate::path_file::load(std::path::Path::new(
                    &p.file,
                ))?))
            }
        }
    }

    /// The points of `path.waypoints` as (t s, x m, y m, φ rad), checked:
    /// four numbers a point, at least two points, times from 0 rising
    /// strictly, and the segments' peak speeds (1.875 × their mean, the
    /// minimum-jerk law's) within [`crate::path_file::MAX_TIP_SPEED`] and
    /// [`crate::path_file::MAX_BUCKET_RATE`].
    fn waypoint_points(&self) -> Result<Vec<[f64; 4]>> {
        use crate::path_file::{MAX_BUCKET_RATE, MAX_TIP_SPEED};
        let v = &self.path.waypoints.0;
        let bad = |why: String| Error::invalid("path.waypoints", self.path.waypoints.text(), &why);
        if v.len() < 8 || !v.len().is_multiple_of(4) {
            return Err(bad(format!(
                "at least 2 points of 4 numbers each (t s, x m, y m, phi deg), so a multiple of 4 numbers: {} given",
                v.len()
            )));
        }
        let pts: Vec<[f64; 4]> = v
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3].to_radians()])
            .collect();
        if pts[0][0] < 0.0 {
            return Err(bad(format!("a first time >= 0 s (it is {} s)", pts[0][0])));
        }
        for (i, w) in pts.windows(2).enumerate() {
            let dt = w[1][0] - w[0][0];
            if !(dt > 0.0) {
                return Err(bad(format!(
                    "times rising strictly: point {} at {} s does not come after point {} at {} s",
                    i + 2,
                    w[1][0],
                    i + 1,
                    w[0][0]
                )));
            }
            let speed = 1.875 * (w[1][1] - w[0][1]).hypot(w[1][2] - w[0][2]) / dt;
            let turn = 1.875 * (w[1][3] - w[0][3]).abs() / dt;
            if !(speed <= MAX_TIP_SPEED && turn <= MAX_BUCKET_RATE) {
                return Err(bad(format!(
                    "segments whose peak tip speed is at most {MAX_TIP_SPEED} m/s and peak bucket rate at most {:.0} deg/s: from point {} to {} they are {speed:.3} m/s and {:.1} deg/s",
                    MAX_BUCKET_RATE.to_degrees(),
                    i + 1,
                    i + 2,
                    turn.to_degrees()
                )));
            }
        }
        Ok(pts)
    }

    /// The keys of the path that its kind does not use are at their
    /// defaults (a value set there would be silently ignored), and the
    /// kind's own path can be formed.
    fn check_path_kind(&self) -> Result<()> {
        let p = &self.path;
        let d = PathParams::default();
        let trench_keys: [(&str, bool); 8] = [
            ("path.start_x", p.start_x == d.start_x),
            ("path.end_x", p.end_x == d.end_x),
            ("path.depth", p.depth == d.depth),
            ("path.duration", p.duration == d.duration),
            (
                "path.bucket_angle_deg",
                p.bucket_angle_deg == d.bucket_angle_deg,
            ),
            ("path.passes", p.passes == d.passes),
            ("path.transfer", p.transfer == d.transfer),
            ("path.clearance", p.clearance == d.clearance),
        ];
        let moved_keys: [(&str, bool); 3] = [
            ("path.offset_x", p.offset_x == d.offset_x),
            ("path.offset_y", p.offset_y == d.offset_y),
            ("path.time_scale", p.time_scale == d.time_scale),
        ];
        let kind = p.kind.text();
        let unused = |key: &str, what: &str| {
            Error::invalid(
                key,
                self.get(key).unwrap_or_default(),
                &format!("its default with path.kind = {kind} ({key} {what})"),
            )
        };
        match p.kind {
            PathKind::Trench => {
                if let Some((k, _)) = moved_keys.iter().find(|k| !k.1) {
                    return Err(unused(k, "moves a waypoint or file path"));
                }
                if !p.waypoints.0.is_empty() {
                    return Err(unused(
                        "path.waypoints",
                        "is read with path.kind = waypoints",
                    ));
                }
                if !p.file.is_empty() {
                    return Err(unused("path.file", "is read with path.kind = file"));
                }
                return Ok(());
            }
            PathKind::Waypoints if !p.file.is_empty() => {
                return Err(unused("path.file", "is read with path.kind = file"));
            }
            PathKind::File if !p.waypoints.0.is_empty() => {
                return Err(unused(
                    "path.waypoints",
                    "is read with path.kind = waypoints",
                ));
            }
            _ => {}
        }
        if let Some((k, _)) = trench_keys.iter().find(|k| !k.1) {
            return Err(unused(
                k,
                "shapes the trench; move this path with path.offset_x, path.offset_y and path.time_scale",
            ));
        }
        let path = self.desired_path()?;
        let (xa, xb) = path.x_range();
        if !(xb - xa <= MAX_TRENCH_M) {
            let key = if p.kind == PathKind::File {
                "path.file"
            } else {
                "path.waypoints"
            };
            return Err(Error::invalid(
                key,
                self.get(key).unwrap_or_default(),
                &format!(
                    "a path spanning at most {MAX_TRENCH_M} m in x (the soil is tabulated every 1 mm along it); this one spans {} m",
                    xb - xa
                ),
            ));
        }
        Ok(())
    }

    /// Length of the run: the moving path plus the hold, s (NaN if the path
    /// cannot be formed; [`Scenario::validate`] says why).
    pub fn run_length(&self) -> f64 {
        self.desired_path().map_or(f64::NAN, |p| p.moving_time()) + self.path.hold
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
        if self.path.kind != PathKind::Trench {
            return self.check_moving_path(arm, &self.desired_path()?);
        }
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

    /// [`Scenario::check_path`] for a waypoint or file path, whose bucket
    /// turns: sampled at least every 35 ms and twice a segment, every point
    /// is reachable and not singular, the desired joint rates stay within
    /// [`MAX_DESIRED_JOINT_RATE`], and the inverse kinematics stays on one
    /// branch (no joint angle jumps by more than [`MAX_IK_JUMP`] between
    /// samples: a wrap of ±π, or a pass through the stretched elbow).
    fn check_moving_path(&self, arm: &Arm, path: &Path) -> Result<Vector3<f64>> {
        let key = if self.path.kind == PathKind::File {
            "path.file"
        } else {
            "path.waypoints"
        };
        let segments = match path {
            Path::Waypoints { points, .. } => points.knots().len() - 1,
            Path::Trench(_) => 1,
        };
        let t_end = path.moving_time();
        let n = ((t_end / 0.035).ceil() as usize)
            .max(2 * segments)
            .clamp(2000, 4_000_000);
        let l3 = arm.params().link_length[2];
        let mut prev: Option<Vector3<f64>> = None;
        for i in 0..=n {
            let t = t_end * i as f64 / n as f64;
            let pt = path.eval(t);
            let phi = pt.bucket_angle;
            let unreachable = Error::PathUnreachable {
                t,
                x: pt.pos[0],
                y: pt.pos[1],
                phi,
            };
            let (sp, cp) = phi.sin_cos();
            let (_, _, c2) = arm.wrist_and_elbow_cos(pt.pos[0], pt.pos[1], (sp, cp));
            if !(1.0 - c2 * c2 >= 1e-12) {
                return Err(unreachable);
            }
            let sol = arm
                .ik_solve(pt.pos[0], pt.pos[1], phi, (sp, cp), self.path.elbow)
                .ok_or(unreachable)?;
            let rates = sol.rates_turning((pt.vel[0], pt.vel[1]), pt.bucket_rate, l3, (sp, cp));
            let q = sol.angles();
            let fast = rates.map_or(f64::INFINITY, |r| r.amax());
            if !(fast <= MAX_DESIRED_JOINT_RATE) {
                return Err(Error::invalid(
                    key,
                    self.get(key).unwrap_or_default(),
                    &format!(
                        "a path whose desired joint rates stay within {MAX_DESIRED_JOINT_RATE} rad/s: at t = {t:.3} s, tip ({:.4}, {:.4}) m, bucket {:.2} deg, they reach {fast:.3e} rad/s (too fast, or too near the stretched or folded elbow)",
                        pt.pos[0],
                        pt.pos[1],
                        phi.to_degrees()
                    ),
                ));
            }
            if let Some(p) = prev {
                let jump = (q - p).amax();
                if !(jump <= MAX_IK_JUMP) {
                    return Err(Error::invalid(
                        key,
                        self.get(key).unwrap_or_default(),
                        &format!(
                            "a path on which the inverse kinematics stays on one branch: at t = {t:.3} s, tip ({:.4}, {:.4}) m, bucket {:.2} deg, a joint angle jumps by {:.1} deg (an angle wrapping past 180 deg, or the elbow passing through the stretched pose)",
                            pt.pos[0],
                            pt.pos[1],
                            phi.to_degrees(),
                            jump.to_degrees()
                        ),
                    ));
                }
            }
            prev = Some(q);
        }
        let p0 = path.eval(0.0);
        arm.ik_solve(
            p0.pos[0],
            p0.pos[1],
            p0.bucket_angle,
            p0.bucket_angle.sin_cos(),
            self.path.elbow,
        )
        .map(|s| s.angles())
        .ok_or(Error::PathUnreachable {
            t: 0.0,
            x: p0.pos[0],
            y: p0.pos[1],
            phi: p0.bucket_angle,
        })
    }

    /// Validates everything and assembles the simulator for `self.controller`.
    pub fn build(&self) -> Result<Simulator> {
        self.check_ranges()?;
        let arm = Arm::try_new(self.arm)?;
        let q0 = self.check_path(&arm)?;
        let soil_p = self.effective_soil();
        let tip0 = arm.tip(&q0);
        let path = self.desired_path()?;
        let (xa, xb) = path.x_range();
        let soil =
            RatchetSoil::try_with_profile(soil_p, self.profile.clone(), &tip0, xa - 1.0, xb + 1.0)?;
        let end = path.eval(path.moving_time());
        let q_end = arm.ik(end.pos[0], end.pos[1], end.bucket_angle, self.path.elbow)?;
        // The poses whose soil modes bound the plant step: a trench's ends;
        // a waypoint or file path's points in the soil, sampled (512 in
        // time: its bucket turns, and the arm's inertia with it), or its
        // ends if none is.
        let mut poses = Vec::new();
        if let Path::Waypoints { .. } = &path {
            let n = 512;
            for i in 0..=n {
                let p = path.eval(path.moving_time() * f64::from(i) / f64::from(n));
                if p.pos[1] < soil_p.ground_y
                    && let Ok(q) = arm.ik(p.pos[0], p.pos[1], p.bucket_angle, self.path.elbow)
                {
                    poses.push(q);
                }
            }
        }
        if poses.is_empty() {
            poses = vec![q0, q_end];
        }
        let dt = self.sim.dt;
        let act = &self.actuator;
        let total = self.run_length();
        // The most substeps the work bound leaves (check_work saw to >= 1 at the
        // given count), so a count suggested or found here also passes it.
        let n_max =
            ((MAX_PLANT_STEPS / (total / dt)).floor()).clamp(1.0, f64::from(MAX_SUBSTEPS)) as u32;
        let stable = |n: u32| check_plant_step(&arm, &soil, act, &poses, dt / n as f64).is_ok();
        // The fewest stable substeps: a shorter plant step is stable once a
        // longer one is, so double to the first stable count, then bisect
        // (a few dozen checks where counting up took up to n_max).
        let stable_n = || {
            let mut hi = 1u32;
            while !stable(hi) {
                if hi >= n_max {
                    return None;
                }
                hi = hi.saturating_mul(2).min(n_max);
            }
            let mut lo = hi / 2; // unstable (or 0)
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if stable(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            Some(hi)
        };
        let too_stiff = |given: &str, mode: String| {
            Error::invalid(
                "sim.substeps",
                given,
                &format!(
                    "a count whose plant step is stable against {mode}, but none up to {n_max} is \
                     (the most the {MAX_PLANT_STEPS:e} plant-step bound allows for this run length \
                     and sim.dt); shorten the run or soften the soil"
                ),
            )
        };
        let substeps = match self.sim.substeps {
            Substeps::Fixed(n) => {
                if let Err(mode) = check_plant_step(&arm, &soil, act, &poses, dt / n as f64) {
                    return Err(match stable_n() {
                        Some(stable) => Error::UnstableTimeStep {
                            h: dt / n as f64,
                            mode,
                            stable_substeps: stable,
                        },
                        None => too_stiff(&n.to_string(), mode),
                    });
                }
                n
            }
            Substeps::Auto => match stable_n() {
                Some(n) => n,
                None => {
                    let h = dt / n_max as f64;
                    let mode = check_plant_step(&arm, &soil, act, &poses, h)
                        .err()
                        .unwrap_or_default();
                    return Err(too_stiff("auto", mode));
                }
            },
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
        Ok(_) => Err(format!(
            "expected a finite number, found {:?}",
            crate::error::cut(s)
        )),
        Err(_) => Err(format!(
            "expected a number, found {:?}",
            crate::error::cut(s)
        )),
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
word_field!(PathKind, "trench | waypoints | file", {
    "trench" => PathKind::Trench,
    "waypoints" => PathKind::Waypoints,
    "file" => PathKind::File,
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
        *self = s.trim().parse().map_err(|_| {
            format!(
                "expected a small non-negative integer, found {:?}",
                crate::error::cut(s)
            )
        })?;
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

/// Comma-separated numbers, or the word `empty` (or nothing) for none.
fn parse_list(s: &str, empty: &str) -> std::result::Result<Vec<f64>, String> {
    let s = s.trim();
    if s.is_empty() || s == empty {
        Ok(Vec::new())
    } else {
        s.split(',').map(parse_num).collect()
    }
}

/// The numbers of `v` as [`parse_list`] reads them (`empty` for none).
fn list_text(v: &[f64], empty: &str) -> String {
    if v.is_empty() {
        empty.into()
    } else {
        v.iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl Field for Vec<f64> {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        *self = parse_list(s, "flat")?;
        Ok(())
    }
    fn text(&self) -> String {
        list_text(self, "flat")
    }
    fn numbers(&self) -> Vec<f64> {
        self.clone()
    }
}

impl Field for PointList {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        self.0 = parse_list(s, "none")?;
        Ok(())
    }
    fn text(&self) -> String {
        list_text(&self.0, "none")
    }
    fn numbers(&self) -> Vec<f64> {
        self.0.clone()
    }
}

impl Field for String {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        let s = s.trim();
        *self = if s == "none" {
            String::new()
        } else {
            s.to_owned()
        };
        Ok(())
    }
    fn text(&self) -> String {
        if self.is_empty() {
            "none".into()
        } else {
            self.clone()
        }
    }
}

impl Field for u64 {
    fn parse_into(&mut self, s: &str) -> std::result::Result<(), String> {
        *self = s.trim().parse().map_err(|_| {
            format!(
                "expected an integer 0..2^64, found {:?}",
                crate::error::cut(s)
            )
        })?;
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
                Ok(n) if (1..=MAX_SUBSTEPS).contains(&n) => Substeps::Fixed(n),
                _ => return Err(format!("an integer from 1 to {MAX_SUBSTEPS}, or auto")),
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
    "path.kind", "trench | waypoints | file", Choice, "the desired path: the level trench below, path.waypoints, or path.file" => { path.kind }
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
    "path.waypoints", "t1, x1, y1, phi1_deg, t2, ... (s, m, m, deg) | none", Finite, "points of path.kind = waypoints, joined by minimum-jerk moves" => { path.waypoints }
    "path.file", "PATH | none", Choice, "CSV (t, x, y, phi_deg) of path.kind = file, relative to the scenario file" => { path.file }
    "path.offset_x", "m", Finite, "added to every x of a waypoint or file path" => { path.offset_x }
    "path.offset_y", "m", Finite, "added to every y of a waypoint or file path" => { path.offset_y }
    "path.time_scale", "-", Positive, "multiplies every time of a waypoint or file path" => { path.time_scale }
    "sim.dt", "s", Positive, "control period" => { sim.dt }
    "sim.substeps", "integer >= 1 | auto", Choice, "plant RK4 substeps per control period" => { sim.substeps }
}

/// Finds a key, or fails with the nearest known key as a suggestion.
pub fn lookup(key: &str) -> Result<&'static KeyInfo> {
    if let Some(k) = KEYS.iter().find(|k| k.key == key) {
        return Ok(k);
    }
    // A suggestion is within `near` edits, so at most `near` characters
    // longer or shorter: other keys are skipped unmeasured (a huge unknown
    // key costs nothing, rather than its length times every key's).
    let near = (key.len() / 2).max(3);
    let len = key.chars().count();
    let best = KEYS
        .iter()
        .filter(|k| k.key.len().abs_diff(len) <= near)
        .map(|k| (levenshtein_to_key(key, k.key), k.key))
        .min()
        .filter(|(d, _)| *d <= near)
        .map(|(_, k)| k.to_owned());
    Err(Error::UnknownKey {
        key: crate::error::cut(key),
        suggestion: best,
    })
}

/// [`levenshtein`] between `text` and an ASCII `pattern` of at most 64
/// characters (every key), bit-parallel (Myers 1999, Hyyrö's form for the
/// global distance): one column of the table per character of `text` in a
/// few word operations, so suggesting a key for a long or garbled one costs
/// little.
fn levenshtein_to_key(text: &str, pattern: &str) -> usize {
    let p = pattern.as_bytes();
    let m = p.len();
    debug_assert!(m <= 64 && pattern.is_ascii());
    if m == 0 {
        return text.chars().count();
    }
    let mut peq = [0u64; 128];
    for (i, &c) in p.iter().enumerate() {
        peq[usize::from(c & 0x7f)] |= 1 << i;
    }
    let top = 1u64 << (m - 1);
    let mask = if m == 64 { u64::MAX } else { (1u64 << m) - 1 };
    let (mut pv, mut mv, mut score) = (mask, 0u64, m);
    for c in text.chars() {
        let eq = if c.is_ascii() { peq[c as usize] } else { 0 };
        let xv = eq | mv;
        let xh = (((eq & pv).wrapping_add(pv)) ^ pv) | eq;
        let mut ph = mv | !(xh | pv);
        let mut mh = pv & xh;
        score = score + usize::from(ph & top != 0) - usize::from(mh & top != 0);
        ph = (ph << 1) | 1;
        mh <<= 1;
        pv = (mh | !(xv | ph)) & mask;
        mv = ph & xv & mask;
    }
    score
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

    fn key_of(e: &Error) -> &str {
        match e {
            Error::InvalidParameter { key, .. } => key,
            other => panic!("not an InvalidParameter: {other:?}"),
        }
    }

    /// The value an error suggests for its key ("...: KEY at most V s here").
    fn suggested(e: &Error) -> String {
        let Error::InvalidParameter { key, allowed, .. } = e else {
            panic!("{e:?}")
        };
        let tail = allowed.split(&format!(": {key} ")).nth(1).expect(allowed);
        tail.trim_start_matches("at most ")
            .trim_start_matches(">= ")
            .split(' ')
            .next()
            .unwrap()
            .to_owned()
    }

    #[test]
    fn empty_text_is_an_error_and_a_bom_is_skipped() {
        for text in [
            "",
            "\n\n  \n",
            "# only a comment\n",
            "meta.every = 3\n",
            "\u{feff}",
        ] {
            let e = Scenario::from_text(text, "f.scn").unwrap_err();
            assert!(e.to_string().contains("empty"), "{text:?}: {e}");
            assert!(e.to_string().starts_with("f.scn:"), "{e}");
        }
        let sc = Scenario::from_text("\u{feff}soil.k_x = 1500\n", "f").unwrap();
        assert_eq!(sc.soil.k[0], 1500.0);
        let t = Scenario::read_text(&b"\xef\xbb\xbfsoil.k_y = 9\n"[..], "f").unwrap();
        assert_eq!(Scenario::from_text(&t, "f").unwrap().soil.k[1], 9.0);
    }

    #[test]
    fn streams_are_read_with_a_cap_and_must_be_utf8() {
        // An endless stream ends in an error naming the source and the cap.
        let e = Scenario::read_text(std::io::repeat(b'#'), "/dev/zero").unwrap_err();
        let m = e.to_string();
        assert!(m.contains("/dev/zero") && m.contains("1 MiB"), "{m}");
        let just = vec![b'#'; MAX_TEXT_BYTES as usize];
        assert!(Scenario::read_text(&just[..], "f").is_ok());
        let e = Scenario::read_text(&b"soil.k_x = 1\nsoil.k_y = \xff\n"[..], "f").unwrap_err();
        assert!(matches!(e, Error::Parse { line: 2, .. }), "{e}");
    }

    #[test]
    fn huge_values_are_echoed_cut() {
        let huge = "9".repeat(100_000);
        let mut sc = Scenario::paper_moving();
        for (k, v) in [
            ("soil.k_x", format!("x{huge}")),
            (&*format!("soil.{huge}"), "1".into()),
        ] {
            let e = sc.set(k, &v).unwrap_err();
            assert!(e.to_string().len() < 400, "{} chars", e.to_string().len());
        }
        let e = Scenario::from_text(&format!("soil.k_x = {huge}x\n"), "f").unwrap_err();
        assert!(e.to_string().len() < 400, "{e}");
        let e = Scenario::from_text(&format!("{huge}\n"), "f").unwrap_err();
        assert!(e.to_string().len() < 400, "{e}");
        sc.profile.surface = vec![1.0; 20_001];
        let e = sc.validate().unwrap_err();
        assert_eq!(key_of(&e), "soil.surface");
        assert!(e.to_string().len() < 400, "{e}");
    }

    #[test]
    fn validate_rejects_what_build_rejects() {
        let cases: [(&str, &str); 4] = [
            ("path.start_x", "5"),               // out of reach
            ("sim.dt", "0.002"),                 // unstable at 1 substep
            ("arm.motor_tau", "1e-9"),           // shorter than the plant step
            ("soil.surface", "1, 0, 0.5, -0.1"), // x not increasing
        ];
        for (k, v) in cases {
            let mut sc = Scenario::paper_moving();
            sc.set(k, v).unwrap();
            let b = sc
                .build()
                .err()
                .unwrap_or_else(|| panic!("{k} = {v} builds"));
            assert_eq!(sc.validate(), Err(b), "{k} = {v}");
        }
        for (name, _) in BUILTINS {
            Scenario::builtin(name).unwrap().validate().unwrap();
        }
    }

    #[test]
    fn endless_runs_are_rejected_naming_the_key_set() {
        let cases: [(&str, &str); 6] = [
            ("sim.dt", "1e-300"),
            ("sim.dt", "5e-324"),
            ("path.duration", "1e308"),
            ("path.hold", "1.7e308"),
            ("path.duration", "1e12"),
            ("path.hold", "1e9"),
        ];
        for (k, v) in cases {
            let mut sc = Scenario::paper_moving();
            sc.set(k, v).unwrap();
            let e = sc.validate().unwrap_err();
            assert_eq!(key_of(&e), k, "{k} = {v}: {e}");
            assert!(e.to_string().contains("plant steps"), "{e}");
            // The setting suggested works.
            let fix = suggested(&e);
            sc.set(k, &fix).unwrap();
            sc.validate()
                .unwrap_or_else(|e2| panic!("{k} = {v}: suggested {fix} fails: {e2}"));
        }
        // Substeps in the hundreds of millions: refused when read, or set.
        let mut sc = Scenario::paper_moving();
        let e = sc.set("sim.substeps", "400000000").unwrap_err();
        assert_eq!(key_of(&e), "sim.substeps");
        assert!(e.to_string().contains("100000"), "{e}");
        sc.sim.substeps = Substeps::Fixed(400_000_000);
        assert_eq!(key_of(&sc.validate().unwrap_err()), "sim.substeps");
        // Within the substep cap but over the work bound with the run length.
        let mut sc = Scenario::paper_moving();
        sc.set("sim.substeps", "100000").unwrap();
        sc.set("path.duration", "200").unwrap();
        let e = sc.validate().unwrap_err();
        assert_eq!(key_of(&e), "sim.substeps");
        let fix = suggested(&e);
        sc.set("sim.substeps", &fix).unwrap();
        sc.validate().unwrap();
        // A passes x transfer overflow names path.transfer.
        let mut sc = Scenario::paper_moving();
        sc.set("path.passes", "3").unwrap();
        sc.set("path.transfer", "1e300").unwrap();
        assert_eq!(key_of(&sc.validate().unwrap_err()), "path.transfer");
    }

    #[test]
    fn the_stable_substeps_suggested_pass_the_work_bound() {
        // dt = 2 ms needs 2 substeps: suggested, and they work.
        let mut sc = Scenario::paper_moving();
        sc.set("sim.dt", "0.002").unwrap();
        match sc.validate() {
            Err(Error::UnstableTimeStep {
                stable_substeps, ..
            }) => {
                sc.set("sim.substeps", &stable_substeps.to_string())
                    .unwrap();
                sc.validate().unwrap();
            }
            other => panic!("{other:?}"),
        }
        // A run so long that 2 substeps break the work bound: no count is
        // suggested, and auto fails the same way.
        let mut sc = Scenario::paper_moving();
        sc.set("sim.dt", "0.002").unwrap();
        sc.set("path.duration", "1.5e7").unwrap();
        let e = sc.validate().unwrap_err();
        assert_eq!(key_of(&e), "sim.substeps", "{e}");
        assert!(e.to_string().contains("shorten the run"), "{e}");
        sc.set("sim.substeps", "auto").unwrap();
        assert_eq!(key_of(&sc.validate().unwrap_err()), "sim.substeps");
    }

    #[test]
    fn pair_and_derived_errors_name_the_key_set() {
        let named = |sets: &[(&str, &str)]| {
            let mut sc = Scenario::layered_rock();
            for (k, v) in sets {
                sc.set(k, v).unwrap();
            }
            key_of(&sc.validate().unwrap_err()).to_owned()
        };
        assert_eq!(named(&[("soil.rock.x_min", "0.8")]), "soil.rock.x_min");
        assert_eq!(named(&[("soil.rock.x_max", "0.6")]), "soil.rock.x_max");
        assert_eq!(
            named(&[("soil.rock.depth_top", "0.5")]),
            "soil.rock.depth_top"
        );
        assert_eq!(
            named(&[("soil.rock.depth_bottom", "0.05")]),
            "soil.rock.depth_bottom"
        );
        let z = &[("soil.sizing", "zelenin"), ("soil.zelenin.blows", "1e307")];
        assert_eq!(named(z), "soil.zelenin.blows");
        assert_eq!(named(&[("path.start_x", "5000")]), "path.start_x");
        assert_eq!(named(&[("path.end_x", "-2000")]), "path.end_x");
    }

    #[test]
    fn round_down_and_up_stay_on_their_side() {
        for x in [1.0, 123.0, 9.99e6, 1e-9, 7e-9, 0.1 + 0.2, 1e300] {
            assert!(round_down(x) <= x && round_down(x) > 0.98 * x, "{x}");
            assert!(round_up(x) >= x && round_up(x) < 1.02 * x, "{x}");
        }
    }

    #[test]
    fn bit_parallel_levenshtein_agrees_with_the_table() {
        let long = ["x".repeat(64), "ab".repeat(40)];
        let words = [
            "",
            "a",
            "soil.kx",
            "soil.k_x",
            "sim.dt",
            "ssim.dtt",
            "path.duraton",
            "zz",
            "séil.k_x",
            "\u{feff}sim.dt",
            "soil.layer1.k_x.soil.layer2.k_x.sim.dt.path.hold.x",
            &long[0],
            &long[1],
        ];
        for a in words {
            for b in KEYS.iter().map(|k| k.key).chain(words) {
                if b.is_ascii() && b.len() <= 64 {
                    assert_eq!(levenshtein_to_key(a, b), levenshtein(a, b), "{a:?} {b:?}");
                }
            }
        }
        assert!(KEYS.iter().all(|k| k.key.is_ascii() && k.key.len() <= 64));
    }

    #[test]
    fn a_huge_unknown_key_is_answered_at_once() {
        // Measuring a 1 MiB key against every key took seconds.
        let t = std::time::Instant::now();
        let e = lookup(&"soil.k_x".repeat(1 << 17)).unwrap_err();
        assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
        assert!(e.to_string().len() < 300, "{e}");
        assert!(matches!(
            e,
            Error::UnknownKey {
                suggestion: None,
                ..
            }
        ));
    }

    #[test]
    fn auto_substeps_are_the_fewest_stable() {
        for dt in ["0.001", "0.002", "0.005", "0.01"] {
            for k in ["1200", "12000", "120000"] {
                let mut sc = Scenario::paper_moving();
                sc.set("sim.dt", dt).unwrap();
                sc.set("soil.k_x", k).unwrap();
                sc.set("soil.k_y", k).unwrap();
                sc.set("sim.substeps", "auto").unwrap();
                let auto = sc.build().unwrap().config().substeps;
                let fewest = (1..=400u32)
                    .find(|&n| {
                        sc.sim.substeps = Substeps::Fixed(n);
                        sc.validate().is_ok()
                    })
                    .unwrap();
                assert_eq!(auto, fewest, "dt {dt}, k {k}");
            }
        }
    }
}
