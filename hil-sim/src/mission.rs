//! The mission as written in a file: one serde type, [`MissionFile`], for the planner's fields
//! of a scenario (TOML, [`crate::scenario`]) and of a one-tick problem (JSON, `vigil solve`).
//!
//! Both files keep the mission's fields at their top level, beside fields of their own (a
//! scenario's robots, targets and how they move; a problem's robot positions, target
//! estimates and warm start). [`split`] reads a document's top-level table into the two parts
//! by [`MissionFile`]'s field names, so that:
//! - each field, its default and its spelling are declared once, here;
//! - an error names the field's path in the file (`sensing_zones[0].cov: ...`), through
//!   `serde_path_to_error` on each part;
//! - a field that belongs to neither part is refused by name.
//!
//! [`MissionFile::config`] is the one mapping from the file to the planner's
//! [`planner::model::Config`]; the defaults are the planner's ([`planner::model::defaults`]).
//!
//! Renamed spellings are refused with an error that names the new one: `control = "sq"`
//! (now `"squared"`), a workspace written as `[x_min, y_min, x_max, y_max]` (now
//! `{ min = [x, y], max = [x, y] }`), and `u_max` (now `[limits] speed`, with
//! `speed_bound = "box"` for the paper's per-axis box).
//!
//! # Formulations
//! `formulation` picks the defaults of the robot's limits ([`LimitsFile`]) and of the sensor's
//! minimum range; a field written in the file overrides it:
//!
//! | | `"flyable"` (default) | `"paper"` |
//! |---|---|---|
//! | `limits.speed` | 1 m/s | 1 m/s |
//! | `limits.speed_bound` | `"norm"`: ‖u‖ ≤ speed | `"box"`: \|u_x\|, \|u_y\| ≤ speed |
//! | `limits.accel` | 2 m/s² | `"none"` |
//! | `limits.standoff`, `standoff_eps` | 0.5 m, 0.05 (braking-aware) | `"none"` |
//! | `sensor.min_range` | 0.2 m | 0 |
//! | `limits.failsafe` | `"retreat"` after `failsafe_after` = 1 tick | `"hold"` |
//! | `belief` | [`FLYABLE_BELIEF`] | `"prior"` |
//! | `w_smooth`, `w_reverse` | [`defaults::W_SMOOTH`], [`defaults::W_REVERSE`] | 0, 0 |
//! | `jammed` | `"ignore"` (`"rescue"` on request: docs/EXPERIMENTS.md, "Resilience over whole runs") | `"ignore"` |
//! | `parked` | `"stay"` (`"pull"` on request: docs/EXPERIMENTS.md, "Resilience over whole runs") | `"stay"` |

use std::collections::BTreeSet;
use std::fmt;

use nalgebra::{Matrix2, Vector2};
use planner::model::{
    defaults, BeliefMode, CommZone, Config, ConfigError, ControlCost, Failsafe, FailsafeMode,
    Jammed, MotionModel, Parked, RobotLimits, SensingZone, SensorModel, SolverSettings, SpeedLimit,
    Standoff, TargetPrior, Workspace,
};
use serde::de::{self, DeserializeOwned, Deserializer, Visitor};
use serde::Deserialize;

/// The planner's side of a mission, as written at the top level of a scenario or problem file.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MissionFile {
    /// Tick period (s).
    pub dt: f64,
    /// Which defaults the robot's limits and the sensor's minimum range take (module docs).
    #[serde(default)]
    pub formulation: Formulation,
    /// The robots' limits; absent fields take the formulation's defaults.
    #[serde(default)]
    pub limits: LimitsFile,
    /// Refused: the speed bound is now `[limits] speed` (see [`Moved`]).
    #[serde(default)]
    pub u_max: Option<Moved>,
    /// w1, weight of the trace (eq. 14a).
    pub w_trace: f64,
    /// w2, weight of the control effort (eq. 14a).
    pub w_control: f64,
    /// w3, weight of the velocity change ‖u − u_prev‖² (`planner::problem`, "The smoothing
    /// terms"); default the formulation's (module docs).
    #[serde(default)]
    pub w_smooth: Option<f64>,
    /// w4, weight of a reversal of the direction of travel (`planner::problem`, "The
    /// smoothing terms"); default the formulation's (module docs).
    #[serde(default)]
    pub w_reverse: Option<f64>,
    /// `"norm"` (the paper's ‖u‖, smoothed by `eta`) or `"squared"`.
    #[serde(default)]
    pub control: ControlKind,
    /// η of the smoothed norm (m/s); default [`defaults::ETA`].
    #[serde(default)]
    pub eta: Option<f64>,
    /// q, the EKF's process noise; the default depends on the file (a scenario's EKF predicts
    /// every tick, [`defaults::PROCESS_NOISE`]; a one-tick problem adds it once, default 0).
    #[serde(default)]
    pub process_noise: Option<f64>,
    /// The planner's target motion model: `"constant_velocity"` (default) or `"random_walk"`.
    #[serde(default)]
    pub motion_model: Option<MotionKind>,
    /// Range–bearing sensor model, for the world's sensors and the planner alike.
    #[serde(default)]
    pub sensor: SensorFile,
    /// Robots closer than this are neighbours (m), for c* (eq. 6).
    pub comm_range: f64,
    /// d_min between two robots' next positions (m).
    pub min_separation: f64,
    /// Optional box for the robots' next positions (m).
    #[serde(default)]
    pub workspace: Option<WorkspaceFile>,
    /// Solver KKT tolerance; default: the planner's for its scalar type.
    #[serde(default)]
    pub tolerance: Option<f64>,
    /// Solver iteration cap per tick; default [`defaults::MAX_ITERATIONS`].
    #[serde(default)]
    pub max_iterations: Option<u16>,
    /// Sensing danger zones.
    #[serde(default)]
    pub sensing_zones: Vec<SensingZoneFile>,
    /// Communication danger zones (jammers).
    #[serde(default)]
    pub comm_zones: Vec<CommZoneFile>,
    /// `"prior"` (the paper) or `"posterior"`: whether the attacks inform the zones' belief
    /// (`planner::belief`); default the formulation's (module docs).
    #[serde(default)]
    pub belief: Option<BeliefKind>,
    /// How the planner treats a robot reported jammed: `"ignore"` (the paper's, and the
    /// default under both formulations) or `"rescue"` (plan it moving as its failsafe does,
    /// pull its neighbours in: `planner::problem`, "A jammed robot"; module docs).
    #[serde(default)]
    pub jammed: Option<JammedKind>,
    /// How the planner treats a robot that came to rest: `"stay"` (the paper's, and the
    /// default under both formulations) or `"pull"` (leash it to its nearest target:
    /// `planner::problem`, "A parked robot"; module docs).
    #[serde(default)]
    pub parked: Option<ParkedKind>,
}

/// `parked`: how the planner treats a robot that came to rest.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ParkedKind {
    /// As every other robot (the paper's).
    Stay,
    /// Leashed to its nearest target.
    Pull,
}

/// `jammed`: how the planner treats a robot reported jammed.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum JammedKind {
    /// As every other robot (the paper's).
    Ignore,
    /// Standing still, with its neighbours pulled in.
    Rescue,
}

/// The `belief` setting as written.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BeliefKind {
    /// The Config's prior on every tick.
    Prior,
    /// The prior and the attack-informed posterior.
    Posterior,
}

/// The flyable formulation's `belief`: the posterior, on the measurements of
/// docs/EXPERIMENTS.md, "Attack-informed zone belief" (200-seed sweeps of fig3 and two-jammers:
/// far fewer jammed and attacked ticks, the mean trace no worse, the exact risk under the
/// prior within its bound at every Solved tick).
pub const FLYABLE_BELIEF: BeliefKind = BeliefKind::Posterior;

/// Which defaults a mission's robot limits take (module docs).
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Limits a small quadrotor or ground robot can fly: a norm speed bound, an acceleration
    /// bound, a standoff from targets, a sensor minimum range.
    #[default]
    Flyable,
    /// The paper's: a per-axis box and nothing else.
    Paper,
}

/// A field that moved: any value is refused with where it went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Moved;

impl<'de> Deserialize<'de> for Moved {
    fn deserialize<D: Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(de::Error::custom(
            "moved: write the bound as `[limits] speed = …` (m/s), with `speed_bound = \"box\"` \
             for the paper's per-axis box, or `formulation = \"paper\"`",
        ))
    }
}

/// The speed bound's shape.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SpeedBound {
    /// ‖u‖ ≤ speed.
    Norm,
    /// |u_x|, |u_y| ≤ speed (the paper's).
    Box,
}

/// A bound that can be switched off: a number, or `"none"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The bound's value.
    Value(f64),
    /// No bound.
    None,
}

impl<'de> Deserialize<'de> for Bound {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Bound;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, or \"none\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Bound, E> {
                Ok(Bound::Value(v))
            }
            #[allow(
                clippy::cast_precision_loss,
                reason = "a bound written as an integer is small"
            )]
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Bound, E> {
                Ok(Bound::Value(v as f64))
            }
            #[allow(
                clippy::cast_precision_loss,
                reason = "a bound written as an integer is small"
            )]
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Bound, E> {
                Ok(Bound::Value(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Bound, E> {
                match v {
                    "none" => Ok(Bound::None),
                    other => Err(E::custom(format!(
                        "unknown bound {other:?}, expected a number or \"none\""
                    ))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// The robots' limits as written in `[limits]` (all optional: the formulation's defaults).
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsFile {
    /// The speed bound (m/s), > 0; default [`defaults::SPEED`].
    pub speed: Option<f64>,
    /// `"norm"` or `"box"`.
    pub speed_bound: Option<SpeedBound>,
    /// a_max (m/s²), or `"none"`: ‖u − u_prev‖ ≤ a_max·dt.
    pub accel: Option<Bound>,
    /// d_s (m), or `"none"`: the standoff from every target's estimate; default
    /// [`defaults::STANDOFF`] (flyable), none (paper).
    pub standoff: Option<Bound>,
    /// ε_s ∈ (0, 0.5), the allowed probability of coming within d_s; default
    /// [`defaults::STANDOFF_EPS`].
    pub standoff_eps: Option<f64>,
    /// What a robot does without a valid command: `"hold"` (paper) or `"retreat"` (flyable).
    pub failsafe: Option<FailsafeKind>,
    /// k ≥ 1: a robot retreats from its k-th tick in a row without a command; default
    /// [`defaults::FAILSAFE_AFTER`].
    pub failsafe_after: Option<u8>,
}

/// `limits.failsafe`: what a robot does on a tick without a valid command.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FailsafeKind {
    /// Stop and hold position.
    Hold,
    /// Move away from the zone means it knows, within its limits ([`planner::retreat`]).
    Retreat,
}

/// Control-effort term of eq. 14a.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ControlKind {
    /// w2·√(‖u‖² + η²).
    #[default]
    Norm,
    /// w2·‖u‖².
    Squared,
}

impl<'de> Deserialize<'de> for ControlKind {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        match s.as_str() {
            "norm" => Ok(ControlKind::Norm),
            "squared" => Ok(ControlKind::Squared),
            "sq" => Err(de::Error::custom("\"sq\" is now spelled \"squared\"")),
            other => Err(de::Error::custom(format!(
                "unknown control {other:?}, expected \"norm\" or \"squared\""
            ))),
        }
    }
}

/// The planner's target motion model.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// State (x, y, vx, vy).
    #[default]
    ConstantVelocity,
    /// Position random walk.
    RandomWalk,
}

/// Sensor model parameters (see [`planner::measurement::information`]); defaults
/// [`defaults::SENSOR_PEAK`] and [`defaults::SENSOR_SHAPE`].
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SensorFile {
    /// Range information at d = 0 (1/m²).
    pub range_peak: f64,
    /// Its decay rate (1/m).
    pub range_shape: f64,
    /// Bearing information at d = 0 (1/rad²).
    pub bearing_peak: f64,
    /// Its decay rate (1/m).
    pub bearing_shape: f64,
    /// The world's sensor takes no measurement of a target nearer than this (m), ≥ 0; the
    /// formulation's default ([`defaults::MIN_RANGE`], or 0 for the paper's).
    pub min_range: Option<f64>,
}

impl Default for SensorFile {
    fn default() -> Self {
        let d = SensorModel::<f64>::default();
        SensorFile {
            range_peak: d.range_peak,
            range_shape: d.range_shape,
            bearing_peak: d.bearing_peak,
            bearing_shape: d.bearing_shape,
            min_range: None,
        }
    }
}

impl SensorFile {
    /// The planner's sensor model.
    pub fn model(&self) -> SensorModel<f64> {
        SensorModel {
            range_peak: self.range_peak,
            range_shape: self.range_shape,
            bearing_peak: self.bearing_peak,
            bearing_shape: self.bearing_shape,
        }
    }
}

/// The workspace box, `{ min = [x, y], max = [x, y] }` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkspaceFile {
    /// Lower corner (m).
    pub min: [f64; 2],
    /// Upper corner (m).
    pub max: [f64; 2],
}

impl<'de> Deserialize<'de> for WorkspaceFile {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Corners {
            min: [f64; 2],
            max: [f64; 2],
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WorkspaceFile;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table { min = [x, y], max = [x, y] }")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, _: A) -> Result<WorkspaceFile, A::Error> {
                Err(de::Error::custom(
                    "[x_min, y_min, x_max, y_max] is now written { min = [x_min, y_min], max = [x_max, y_max] }",
                ))
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<WorkspaceFile, A::Error> {
                let c = Corners::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(WorkspaceFile {
                    min: c.min,
                    max: c.max,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A sensing danger zone.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensingZoneFile {
    /// μ, the mean of the hostile sensor's position (m).
    pub mean: [f64; 2],
    /// Σ (m²), rows.
    pub cov: [[f64; 2]; 2],
    /// Disc radius (m).
    pub radius: f64,
    /// ε1, the allowed probability of entering, in (0, 0.5).
    pub eps: f64,
}

impl SensingZoneFile {
    /// The zone as the planner knows it (its mean and covariance, not a true centre).
    pub fn zone(&self) -> SensingZone<f64> {
        SensingZone {
            mean: Vector2::from(self.mean),
            cov: matrix2(&self.cov),
            radius: self.radius,
            eps: self.eps,
        }
    }
}

/// A communication danger zone (jammer).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CommZoneFile {
    /// μ, the mean of the jammer's position (m).
    pub mean: [f64; 2],
    /// Σ (m²), rows.
    pub cov: [[f64; 2]; 2],
    /// δ2, the least signal-to-jamming ratio a/c* (eq. 3).
    pub delta: f64,
    /// ε2, the required probability that a/c* ≥ δ2, in (0.5, 1).
    pub eps: f64,
}

impl CommZoneFile {
    /// The zone as the planner knows it (its mean and covariance, not a true position).
    pub fn zone(&self) -> CommZone<f64> {
        CommZone {
            mean: Vector2::from(self.mean),
            cov: matrix2(&self.cov),
            delta: self.delta,
            eps: self.eps,
        }
    }
}

/// A 2×2 matrix from rows, as written in scenario and problem files.
pub fn matrix2(m: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(m[0][0], m[0][1], m[1][0], m[1][1])
}

impl MissionFile {
    /// The robots' limits: the file's, the formulation's defaults where it sets none.
    pub fn limits(&self) -> RobotLimits<f64> {
        let l = &self.limits;
        let paper = self.formulation == Formulation::Paper;
        let speed = l.speed.unwrap_or(defaults::SPEED);
        let bound = l.speed_bound.unwrap_or(if paper {
            SpeedBound::Box
        } else {
            SpeedBound::Norm
        });
        let or_default = |b: Option<Bound>, flyable: Option<f64>| match b {
            Some(Bound::Value(v)) => Some(v),
            Some(Bound::None) => None,
            None => flyable.filter(|_| !paper),
        };
        RobotLimits {
            speed: match bound {
                SpeedBound::Norm => SpeedLimit::Norm(speed),
                SpeedBound::Box => SpeedLimit::Box(speed),
            },
            accel: or_default(l.accel, Some(defaults::ACCEL)),
            standoff: or_default(l.standoff, Some(defaults::STANDOFF)).map(|distance| Standoff {
                distance,
                eps: l.standoff_eps.unwrap_or(defaults::STANDOFF_EPS),
            }),
            failsafe: Failsafe {
                mode: match l.failsafe {
                    Some(FailsafeKind::Hold) => FailsafeMode::Hold,
                    Some(FailsafeKind::Retreat) => FailsafeMode::Retreat,
                    None if paper => FailsafeMode::Hold,
                    None => RobotLimits::<f64>::flyable().failsafe.mode,
                },
                after_ticks: l.failsafe_after.unwrap_or(defaults::FAILSAFE_AFTER),
            },
        }
    }

    /// The world's sensor minimum range (m): the file's, or the formulation's default.
    pub fn min_range(&self) -> f64 {
        self.sensor.min_range.unwrap_or(match self.formulation {
            Formulation::Flyable => defaults::MIN_RANGE,
            Formulation::Paper => 0.0,
        })
    }

    /// The `belief` setting: the file's, or the formulation's default.
    pub fn belief(&self) -> BeliefMode {
        match self.belief.unwrap_or(match self.formulation {
            Formulation::Flyable => FLYABLE_BELIEF,
            Formulation::Paper => BeliefKind::Prior,
        }) {
            BeliefKind::Prior => BeliefMode::Prior,
            BeliefKind::Posterior => BeliefMode::Posterior,
        }
    }

    /// The planner's Config for `n_robots` robots with the given target priors, validated.
    /// `process_noise` is the file kind's default q when the file sets none.
    pub fn config(
        &self,
        n_robots: usize,
        targets: impl IntoIterator<Item = TargetPrior<f64>>,
        process_noise: f64,
    ) -> Result<Config<f64>, ConfigError> {
        use planner::model::{Field, Reason};
        let over = |field| ConfigError::new(field, Reason::OverCapacity);
        planner::model::check_count(n_robots, planner::capacity::MAX_ROBOTS, Field::Robots)?;
        let mut c = Config::new(n_robots, self.dt, defaults::SPEED);
        c.limits = self.limits();
        c.workspace = self.workspace.map(|w| Workspace {
            min: Vector2::from(w.min),
            max: Vector2::from(w.max),
        });
        c.w_trace = self.w_trace;
        c.w_control = self.w_control;
        let flyable = self.formulation == Formulation::Flyable;
        c.w_smooth = self
            .w_smooth
            .unwrap_or(if flyable { defaults::W_SMOOTH } else { 0.0 });
        c.w_reverse = self
            .w_reverse
            .unwrap_or(if flyable { defaults::W_REVERSE } else { 0.0 });
        c.control = match self.control {
            ControlKind::Norm => ControlCost::Norm {
                eta: self.eta.unwrap_or(defaults::ETA),
            },
            ControlKind::Squared => ControlCost::Squared,
        };
        c.sensor = self.sensor.model();
        c.motion = match self.motion_model.unwrap_or_default() {
            MotionKind::ConstantVelocity => MotionModel::ConstantVelocity,
            MotionKind::RandomWalk => MotionModel::RandomWalk,
        };
        c.process_noise = self.process_noise.unwrap_or(process_noise);
        for t in targets {
            c.targets.push(t).map_err(|_| over(Field::Targets))?;
        }
        for z in &self.sensing_zones {
            c.sensing_zones
                .push(z.zone())
                .map_err(|_| over(Field::SensingZones))?;
        }
        for z in &self.comm_zones {
            c.comm_zones
                .push(z.zone())
                .map_err(|_| over(Field::CommZones))?;
        }
        c.comm_range = self.comm_range;
        c.min_separation = self.min_separation;
        c.belief = self.belief();
        // "ignore" under both formulations: with the retreat and the belief on, "rescue" freed
        // no more robots (docs/EXPERIMENTS.md, "All four together"), and the MCU images leave it
        // out (planner feature `rescue`).
        c.jammed = match self.jammed.unwrap_or(JammedKind::Ignore) {
            JammedKind::Ignore => Jammed::Ignore,
            JammedKind::Rescue => Jammed::Rescue,
        };
        // "stay" under both formulations: "pull" doubled the jammed robot-ticks on two-jammers
        // with the retreat and the belief on (docs/EXPERIMENTS.md, "Resilience over whole runs").
        c.parked = match self.parked.unwrap_or(ParkedKind::Stay) {
            ParkedKind::Stay => Parked::Stay,
            ParkedKind::Pull => Parked::Pull,
        };
        c.solver = SolverSettings {
            tolerance: self.tolerance,
            max_iterations: self
                .max_iterations
                .unwrap_or(SolverSettings::<f64>::default().max_iterations),
        };
        c.validate()?;
        Ok(c)
    }
}

/// A file refused by [`split`]: the field's path and why.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// The field's path (`comm_zones[0].delta`); empty for the whole file.
    pub path: String,
    /// The reason, on one line.
    pub reason: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{}: {}", self.path, self.reason)
        }
    }
}

impl std::error::Error for FieldError {}

/// A document's top-level table, TOML or JSON.
pub trait Table: Sized + Default {
    /// The table's value type, itself a serde deserializer.
    type Value: for<'de> Deserializer<'de, Error = Self::Error>;
    /// The value deserializer's error.
    type Error: de::Error;
    /// The keys.
    fn keys(&self) -> Vec<String>;
    /// Removes the entry `key`.
    fn remove_entry(&mut self, key: &str) -> Option<(String, Self::Value)>;
    /// Adds an entry.
    fn insert_entry(&mut self, key: String, value: Self::Value);
    /// The table as a value.
    fn into_value(self) -> Self::Value;
    /// An error's reason, without the location the path already gives.
    fn reason(e: &Self::Error) -> String;

    /// Moves every entry whose key is in `keys` into a new table.
    fn take(&mut self, keys: &BTreeSet<&str>) -> Self {
        let mut out = Self::default();
        for k in self.keys().iter().filter(|k| keys.contains(k.as_str())) {
            if let Some((k, v)) = self.remove_entry(k) {
                out.insert_entry(k, v);
            }
        }
        out
    }
}

impl Table for toml::Table {
    type Value = toml::Value;
    type Error = toml::de::Error;
    fn keys(&self) -> Vec<String> {
        toml::Table::keys(self).cloned().collect()
    }
    fn remove_entry(&mut self, key: &str) -> Option<(String, toml::Value)> {
        toml::Table::remove_entry(self, key)
    }
    fn insert_entry(&mut self, key: String, value: toml::Value) {
        self.insert(key, value);
    }
    fn into_value(self) -> toml::Value {
        toml::Value::Table(self)
    }
    fn reason(e: &toml::de::Error) -> String {
        e.message().to_string()
    }
}

impl Table for serde_json::Map<String, serde_json::Value> {
    type Value = serde_json::Value;
    type Error = serde_json::Error;
    fn keys(&self) -> Vec<String> {
        serde_json::Map::keys(self).cloned().collect()
    }
    fn remove_entry(&mut self, key: &str) -> Option<(String, serde_json::Value)> {
        serde_json::Map::remove_entry(self, key)
    }
    fn insert_entry(&mut self, key: String, value: serde_json::Value) {
        self.insert(key, value);
    }
    fn into_value(self) -> serde_json::Value {
        serde_json::Value::Object(self)
    }
    fn reason(e: &serde_json::Error) -> String {
        e.to_string()
    }
}

/// Reads a document's top-level table as the mission's fields and the file kind's own
/// fields `W` (a struct with `deny_unknown_fields`). A key that is neither is refused by name.
pub fn split<T: Table, W: DeserializeOwned>(mut table: T) -> Result<(MissionFile, W), FieldError> {
    let mission_keys: BTreeSet<&str> = struct_fields::<MissionFile>().iter().copied().collect();
    let own_keys: BTreeSet<&str> = struct_fields::<W>().iter().copied().collect();
    if let Some(k) = table
        .keys()
        .into_iter()
        .find(|k| !mission_keys.contains(k.as_str()) && !own_keys.contains(k.as_str()))
    {
        let reason = match closest(&k, mission_keys.iter().chain(own_keys.iter())) {
            Some(known) => format!("unknown field, did you mean `{known}`?"),
            None => "unknown field".into(),
        };
        return Err(FieldError { path: k, reason });
    }
    let mission = table.take(&mission_keys);
    let mission: MissionFile = deserialize::<T, _>(mission.into_value())?;
    let own: W = deserialize::<T, _>(table.into_value())?;
    Ok((mission, own))
}

/// The known name nearest to `typed` (Levenshtein distance, at most a third of its length and at
/// most 3 edits), for "did you mean".
fn closest<'k>(typed: &str, known: impl Iterator<Item = &'k &'k str>) -> Option<&'k str> {
    let limit = (typed.chars().count() / 3).clamp(1, 3);
    known
        .map(|k| (strsim::levenshtein(typed, k), *k))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, k)| k)
}

fn deserialize<T: Table, V: DeserializeOwned>(value: T::Value) -> Result<V, FieldError> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        FieldError {
            path: if path == "." { String::new() } else { path },
            reason: one_line(&T::reason(e.inner())),
        }
    })
}

/// Whitespace runs (a TOML error's line breaks among them) as single spaces.
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The field names a struct's derived `Deserialize` asks for (what `deserialize_struct`
/// receives), read by a deserializer that records them and then refuses.
fn struct_fields<T: DeserializeOwned>() -> &'static [&'static str] {
    struct Probe<'a>(&'a mut &'static [&'static str]);
    impl<'de> Deserializer<'de> for Probe<'_> {
        type Error = de::value::Error;
        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _name: &'static str,
            fields: &'static [&'static str],
            _visitor: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            Err(de::Error::custom("probed"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(Probe(&mut fields));
    fields
}

#[cfg(test)]
#[allow(clippy::float_cmp, reason = "the defaults pass through unchanged")]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Own {
        robots: u32,
    }

    const BASE: &str = "dt = 0.1\nw_trace = 1.0\nw_control = 0.1\n\
                        comm_range = 5.0\nmin_separation = 0.2\nrobots = 2\n";

    fn toml_doc(extra: &str) -> Result<(MissionFile, Own), FieldError> {
        let t: toml::Table = toml::from_str(&format!("{BASE}{extra}")).unwrap();
        split(t)
    }

    #[test]
    fn the_mission_fields_are_the_structs_own() {
        let f = struct_fields::<MissionFile>();
        assert!(f.contains(&"dt") && f.contains(&"comm_zones") && f.contains(&"eta"));
        assert_eq!(struct_fields::<Own>(), ["robots"]);
    }

    #[test]
    fn both_parts_are_read_and_defaults_come_from_the_planner() {
        let (m, own) = toml_doc("").unwrap();
        assert_eq!(own.robots, 2);
        let c = m.config(2, [], defaults::PROCESS_NOISE).unwrap();
        assert_eq!(c.control, ControlCost::Norm { eta: defaults::ETA });
        assert_eq!(c.solver, SolverSettings::default());
        assert_eq!(c.sensor, SensorModel::default());
        assert_eq!(c.process_noise, defaults::PROCESS_NOISE);
        let c = m.config(2, [], 0.0).unwrap();
        assert_eq!(c.process_noise, 0.0);
    }

    #[test]
    fn an_unknown_field_is_refused_by_name() {
        let e = toml_doc("w_trase = 3.0\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "w_trase: unknown field, did you mean `w_trace`?"
        );
        let e = toml_doc("w_controll = 3.0\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "w_controll: unknown field, did you mean `w_control`?"
        );
        let e = toml_doc("colour = 3\n").unwrap_err();
        assert_eq!(e.to_string(), "colour: unknown field");
        let e = toml_doc("[sensor]\nrange_peek = 3.0\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("sensor.range_peek: unknown field `range_peek`"),
            "{e}"
        );
    }

    #[test]
    fn a_type_error_names_the_path() {
        let zone = "[[comm_zones]]\nmean = [0.0, 0.0]\ncov = [[0.1, 0.0], [0.0, 0.1]]\n\
                    delta = \"x\"\neps = 0.9\n";
        let e = toml_doc(zone).unwrap_err();
        assert!(e.to_string().starts_with("comm_zones[0].delta: "), "{e}");
        let json: serde_json::Map<String, serde_json::Value> = serde_json::from_str(
            r#"{"dt": 0.1, "limits": {"speed": "fast"}, "w_trace": 1, "w_control": 0.1,
                "comm_range": 5, "min_separation": 0.2, "robots": 2}"#,
        )
        .unwrap();
        let e = split::<_, Own>(json).unwrap_err();
        assert!(e.to_string().starts_with("limits.speed: "), "{e}");
    }

    #[test]
    fn renamed_spellings_name_the_new_one() {
        let e = toml_doc("control = \"sq\"\n").unwrap_err();
        assert_eq!(e.to_string(), "control: \"sq\" is now spelled \"squared\"");
        let e = toml_doc("workspace = [-1.0, -1.0, 1.0, 1.0]\n").unwrap_err();
        assert!(e.to_string().contains("{ min = [x_min, y_min]"), "{e}");
        let e = toml_doc("u_max = 1.0\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("u_max: moved: write the bound as `[limits] speed"),
            "{e}"
        );
        let (m, _) = toml_doc(
            "control = \"squared\"\nworkspace = { min = [-1.0, -2.0], max = [1.0, 2.0] }\n",
        )
        .unwrap();
        assert_eq!(m.control, ControlKind::Squared);
        assert_eq!(
            m.workspace,
            Some(WorkspaceFile {
                min: [-1.0, -2.0],
                max: [1.0, 2.0]
            })
        );
    }

    #[test]
    fn the_paper_plans_with_the_prior_and_flyable_with_the_posterior_unless_told() {
        let belief = |text: &str| toml_doc(text).unwrap().0.config(2, [], 0.0).unwrap().belief;
        assert_eq!(belief("formulation = \"paper\"\n"), BeliefMode::Prior);
        assert_eq!(belief(""), BeliefMode::Posterior);
        assert_eq!(belief("belief = \"prior\"\n"), BeliefMode::Prior);
        assert_eq!(
            belief("formulation = \"paper\"\nbelief = \"posterior\"\n"),
            BeliefMode::Posterior
        );
        let e = toml_doc("belief = \"learned\"\n").unwrap_err();
        assert!(e.to_string().starts_with("belief:"), "{e}");
    }

    #[test]
    fn the_formulation_sets_the_limits_defaults_and_a_field_overrides_them() {
        let (m, _) = toml_doc("").unwrap();
        assert_eq!(m.limits(), RobotLimits::flyable());
        assert_eq!(m.min_range(), defaults::MIN_RANGE);
        let (m, _) = toml_doc("formulation = \"paper\"\n").unwrap();
        assert_eq!(m.limits(), RobotLimits::paper(defaults::SPEED));
        assert_eq!(m.min_range(), 0.0);
        let c = m.config(2, [], 0.0).unwrap();
        assert_eq!(c.limits, RobotLimits::paper(1.0));
        let (m, _) =
            toml_doc("formulation = \"paper\"\n[limits]\nspeed = 1.5\naccel = 3\n").unwrap();
        let l = m.limits();
        assert_eq!(
            (l.speed, l.accel, l.standoff),
            (SpeedLimit::Box(1.5), Some(3.0), None)
        );
        let (m, _) = toml_doc(
            "[limits]\nspeed_bound = \"box\"\naccel = \"none\"\nstandoff = 0.8\n\
             standoff_eps = 0.1\n[sensor]\nmin_range = 0.0\n",
        )
        .unwrap();
        let l = m.limits();
        assert_eq!(l.speed, SpeedLimit::Box(1.0));
        assert_eq!(l.accel, None);
        assert_eq!(
            l.standoff,
            Some(Standoff {
                distance: 0.8,
                eps: 0.1
            })
        );
        assert_eq!(m.min_range(), 0.0);
        let e = toml_doc("[limits]\naccel = \"off\"\n").unwrap_err();
        assert!(
            e.to_string().starts_with("limits.accel: unknown bound"),
            "{e}"
        );
        let (m, _) = toml_doc("[limits]\nstandoff = 0.5\nstandoff_eps = 0.7\n").unwrap();
        let e = m.config(2, [], 0.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "limits.standoff_eps: out of range, need 0 < eps < 0.5"
        );
    }

    #[test]
    fn too_many_zones_is_an_error_not_a_truncation() {
        let zone = "[[sensing_zones]]\nmean = [0.0, 0.0]\ncov = [[0.1, 0.0], [0.0, 0.1]]\n\
                    radius = 1.0\neps = 0.1\n";
        let (m, _) = toml_doc(&zone.repeat(planner::capacity::MAX_SENSING_ZONES + 1)).unwrap();
        let e = m.config(2, [], 0.0).unwrap_err();
        assert_eq!(e.to_string(), "sensing_zones: over capacity");
    }
}
