//! Scenario files: the world (robots, targets and how they move, danger zones) and the planner's
//! configuration, in TOML.
//!
//! The format is documented field by field in `scenarios/README.md`. Field names follow the
//! planner's own (`dt`, `u_max`, `sensing_zones[0].radius`), so an error from
//! [`planner::model::Config::validate`] names the field as written in the file.
//!
//! Loading is all-or-nothing: [`Scenario::from_toml`] parses (a syntax or type error names its
//! path, through `serde_path_to_error`), checks the world fields, builds the planner's
//! [`Config`] and validates it. A scenario that loads can be run.

use std::fmt;

use nalgebra::{Matrix4, Vector2, Vector4};
use planner::capacity::{MAX_ROBOTS, MAX_TARGETS};
use planner::model::{defaults, Config, ConfigError, Field, TargetPrior};
use serde::Deserialize;

use crate::mission::{self, MissionFile};

/// A scenario as written in its TOML file: the world's fields, and the mission's
/// ([`MissionFile`], at the same top level of the file).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name: the default output folder is `runs/<name>-<seed>/`.
    pub name: String,
    /// One line for `vigil scenarios`.
    pub description: String,
    /// Ticks to run unless `--ticks` says otherwise.
    pub ticks: u32,
    /// Seed unless `--seed` says otherwise.
    pub seed: u64,
    /// Robots.
    pub robots: Vec<RobotFile>,
    /// Targets.
    pub targets: Vec<TargetFile>,
    /// The planner's fields: dt, u_max, weights, sensor, zones, solver settings.
    pub mission: MissionFile,
    /// Where the zones truly are, when not drawn from their priors (`[truth_offset]`).
    pub truth_offset: TruthOffset,
}

/// `[truth_offset]`: zones whose true centre is not drawn from N(μ, Σ) but placed at
/// Mahalanobis distance k from μ, `μ + k·L·u` (LLᵀ = Σ), in a direction u drawn per seed
/// (uniform): a badly placed prior, off by k standard deviations. One k ≥ 0 per zone, in the
/// zones' order; a zone past the list's end is drawn from its prior.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TruthOffset {
    /// k per sensing zone.
    #[serde(default)]
    pub sensing: Vec<f64>,
    /// k per communication zone.
    #[serde(default)]
    pub comm: Vec<f64>,
}

/// The world's own fields of a scenario file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFields {
    name: String,
    description: String,
    #[serde(default = "default_ticks")]
    ticks: u32,
    #[serde(default)]
    seed: u64,
    robots: Vec<RobotFile>,
    targets: Vec<TargetFile>,
    #[serde(default)]
    truth_offset: TruthOffset,
}

fn default_ticks() -> u32 {
    300
}

/// One robot.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    /// Start position (m).
    pub position: [f64; 2],
}

/// How a target truly moves.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TargetMotion {
    /// Constant velocity along a straight line.
    Line {
        /// Velocity (m/s).
        velocity: [f64; 2],
    },
    /// Counter-clockwise circle through the start position.
    Circle {
        /// Centre of the circle (m); the radius is the start position's distance to it.
        centre: [f64; 2],
        /// Speed along the circle (m/s).
        speed: f64,
    },
    /// Random walk: each tick the position moves by dt·v with v ~ N(0, sigma²·I).
    RandomWalk {
        /// Standard deviation of each velocity component (m/s).
        sigma: f64,
    },
}

/// One target.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    /// True start position (m).
    pub position: [f64; 2],
    /// How it moves.
    pub motion: TargetMotion,
    /// The planner's prior: standard deviations of the position (m) and of the velocity (m/s).
    /// The prior mean is the true start state plus a draw from this covariance (seeded).
    pub prior_std: [f64; 2],
}

/// Why a scenario was refused. Its `Display` is `field: reason`; the caller prefixes the file.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioError {
    /// TOML syntax or a field of the wrong type, missing or unknown.
    Parse {
        /// The field's path (`targets[1].motion.speed`), empty at the top level.
        path: String,
        /// The reason.
        reason: String,
    },
    /// A value out of range.
    Invalid {
        /// The field's path.
        path: String,
        /// The reason.
        reason: String,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Parse { path, reason } if path.is_empty() || path == "." => {
                write!(f, "{reason}")
            }
            ScenarioError::Parse { path, reason } | ScenarioError::Invalid { path, reason } => {
                write!(f, "{path}: {reason}")
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

fn invalid(path: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        path: path.into(),
        reason: reason.into(),
    }
}

/// The built-in scenarios: (name, TOML text). Also in `scenarios/`.
pub const BUILTIN: &[(&str, &str)] = &[
    ("fig3", include_str!("../../scenarios/fig3.toml")),
    ("fig2", include_str!("../../scenarios/fig2.toml")),
    (
        "fig2-aniso",
        include_str!("../../scenarios/fig2-aniso.toml"),
    ),
    ("line", include_str!("../../scenarios/line.toml")),
    (
        "two-jammers",
        include_str!("../../scenarios/two-jammers.toml"),
    ),
    (
        "random-walk",
        include_str!("../../scenarios/random-walk.toml"),
    ),
];

/// The scenario `vigil sil` runs without `--scenario`.
pub const DEFAULT_SCENARIO: &str = "fig3";

impl Scenario {
    /// Parses and validates a scenario.
    pub fn from_toml(text: &str) -> Result<Scenario, ScenarioError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: String::new(),
            reason: mission::one_line(&e.to_string()),
        })?;
        let (mission, w): (MissionFile, WorldFields) =
            mission::split(table).map_err(|e| ScenarioError::Parse {
                path: e.path,
                reason: e.reason,
            })?;
        let s = Scenario {
            name: w.name,
            description: w.description,
            ticks: w.ticks,
            seed: w.seed,
            robots: w.robots,
            targets: w.targets,
            mission,
            truth_offset: w.truth_offset,
        };
        s.validate()?;
        Ok(s)
    }

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Option<Result<Scenario, ScenarioError>> {
        Scenario::builtin_text(name).map(Scenario::from_toml)
    }

    /// A built-in scenario's TOML text by name.
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    /// What is valid but suspicious about the start: robots closer than `min_separation` to
    /// each other, a robot or target outside the workspace, a robot inside a sensing zone's disc
    /// around its mean or inside a target's standoff. Each makes the first ticks Infeasible
    /// (or a recovery), which a run would report without saying why; `vigil` prints them as
    /// warnings before it runs. One line per finding, naming the fields.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let at = |p: [f64; 2]| Vector2::from(p);
        let sep = self.mission.min_separation;
        for (i, a) in self.robots.iter().enumerate() {
            for (j, b) in self.robots.iter().enumerate().skip(i + 1) {
                let d = (at(a.position) - at(b.position)).norm();
                if d < sep {
                    w.push(format!(
                        "robots[{i}] and robots[{j}] start {d:.2} m apart, closer than \
                         min_separation {sep} m"
                    ));
                }
            }
        }
        if let Some(ws) = &self.mission.workspace {
            let outside = |p: [f64; 2]| (0..2).any(|k| p[k] < ws.min[k] || p[k] > ws.max[k]);
            let starts = self.robots.iter().map(|r| ("robots", r.position));
            let targets = self.targets.iter().map(|t| ("targets", t.position));
            let mut index = [0usize; 2];
            for (what, p) in starts.chain(targets) {
                let k = usize::from(what == "targets");
                let i = index[k];
                index[k] += 1;
                if outside(p) {
                    w.push(format!(
                        "{what}[{i}].position ({}, {}) is outside the workspace \
                         ({}, {})..({}, {})",
                        p[0], p[1], ws.min[0], ws.min[1], ws.max[0], ws.max[1]
                    ));
                }
            }
        }
        for (i, r) in self.robots.iter().enumerate() {
            for (k, z) in self.mission.sensing_zones.iter().enumerate() {
                let d = (at(r.position) - at(z.mean)).norm();
                if d < z.radius {
                    w.push(format!(
                        "robots[{i}] starts {d:.2} m from sensing_zones[{k}].mean, inside its \
                         radius {} m",
                        z.radius
                    ));
                }
            }
            if let Some(st) = self.mission.limits().standoff {
                for (j, t) in self.targets.iter().enumerate() {
                    let d = (at(r.position) - at(t.position)).norm();
                    if d < st.distance {
                        w.push(format!(
                            "robots[{i}] starts {d:.2} m from targets[{j}], inside the standoff \
                             limits.standoff {} m",
                            st.distance
                        ));
                    }
                }
            }
        }
        w
    }

    /// Checks the world's fields, then the planner's config (whose errors name the field).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.ticks == 0 {
            return Err(invalid("ticks", "must be at least 1"));
        }
        if self.robots.len() > MAX_ROBOTS {
            return Err(invalid("robots", format!("more than {MAX_ROBOTS}")));
        }
        if self.targets.is_empty() {
            return Err(invalid("targets", "at least one target is needed"));
        }
        if self.targets.len() > MAX_TARGETS {
            return Err(invalid("targets", format!("more than {MAX_TARGETS}")));
        }
        // The wire carries time in whole ms: the period must be a whole number of them.
        let dt = self.mission.dt;
        if dt.is_finite() && dt > 0.0 {
            let ms = dt * 1000.0;
            if (ms - ms.round()).abs() > 1e-9 || ms.round() < 1.0 {
                return Err(invalid("dt", "must be a whole number of milliseconds"));
            }
        }
        let offsets = [
            (
                "sensing",
                &self.truth_offset.sensing,
                self.mission.sensing_zones.len(),
            ),
            (
                "comm",
                &self.truth_offset.comm,
                self.mission.comm_zones.len(),
            ),
        ];
        for (kind, ks, zones) in offsets {
            if ks.len() > zones {
                return Err(invalid(
                    format!("truth_offset.{kind}"),
                    format!("{} entries for {zones} {kind} zones", ks.len()),
                ));
            }
            if let Some(i) = ks.iter().position(|k| !(k.is_finite() && *k >= 0.0)) {
                return Err(invalid(
                    format!("truth_offset.{kind}[{i}]"),
                    "must be finite and >= 0",
                ));
            }
        }
        let min_range = self.mission.min_range();
        if !(min_range.is_finite() && min_range >= 0.0) {
            return Err(invalid("sensor.min_range", "must be finite and >= 0"));
        }
        for (i, r) in self.robots.iter().enumerate() {
            if !r.position.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!("robots[{i}].position"), "not finite"));
            }
        }
        for (i, t) in self.targets.iter().enumerate() {
            if !t.position.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!("targets[{i}].position"), "not finite"));
            }
            if !t.prior_std.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(invalid(
                    format!("targets[{i}].prior_std"),
                    "must be finite and > 0",
                ));
            }
            match t.motion {
                TargetMotion::Line { velocity } => {
                    if !velocity.iter().all(|v| v.is_finite()) {
                        return Err(invalid(
                            format!("targets[{i}].motion.velocity"),
                            "not finite",
                        ));
                    }
                }
                TargetMotion::Circle { centre, speed } => {
                    if !centre.iter().all(|v| v.is_finite()) {
                        return Err(invalid(format!("targets[{i}].motion.centre"), "not finite"));
                    }
                    if !speed.is_finite() {
                        return Err(invalid(format!("targets[{i}].motion.speed"), "not finite"));
                    }
                    let r = (Vector2::from(t.position) - Vector2::from(centre)).norm();
                    if r < 1e-6 {
                        return Err(invalid(
                            format!("targets[{i}].motion.centre"),
                            "the start position is on the centre: radius 0",
                        ));
                    }
                }
                TargetMotion::RandomWalk { sigma } => {
                    if !(sigma.is_finite() && sigma >= 0.0) {
                        return Err(invalid(
                            format!("targets[{i}].motion.sigma"),
                            "must be finite and ≥ 0",
                        ));
                    }
                }
            }
        }
        self.config_with_prior_means(None).map(|_| ())
    }

    /// The planner's configuration with each target's prior mean at its true start state.
    pub fn config(&self) -> Result<Config<f64>, ScenarioError> {
        self.config_with_prior_means(None)
    }

    /// The planner's configuration; `prior_means` replaces the targets' prior means (the world
    /// draws them per run).
    pub fn config_with_prior_means(
        &self,
        prior_means: Option<&[Vector4<f64>]>,
    ) -> Result<Config<f64>, ScenarioError> {
        let priors = self.targets.iter().enumerate().map(|(i, t)| {
            let mean = prior_means
                .and_then(|m| m.get(i).copied())
                .unwrap_or_else(|| self.true_start_state(i));
            let (sp, sv) = (t.prior_std[0], t.prior_std[1]);
            let cov = Matrix4::from_diagonal(&Vector4::new(sp * sp, sp * sp, sv * sv, sv * sv));
            TargetPrior { mean, cov }
        });
        self.mission
            .config(self.robots.len(), priors, defaults::PROCESS_NOISE)
            .map_err(|e| config_error(&e))
    }

    /// Target `i`'s true start state (x, y, vx, vy).
    pub fn true_start_state(&self, i: usize) -> Vector4<f64> {
        let t = &self.targets[i];
        let v = match t.motion {
            TargetMotion::Line { velocity } => Vector2::from(velocity),
            TargetMotion::Circle { centre, speed } => {
                let r = Vector2::from(t.position) - Vector2::from(centre);
                // Counter-clockwise: the tangent is r rotated by +90°.
                Vector2::new(-r.y, r.x) * (speed / r.norm())
            }
            TargetMotion::RandomWalk { .. } => Vector2::zeros(),
        };
        Vector4::new(t.position[0], t.position[1], v.x, v.y)
    }
}

/// A planner validation error, with the field renamed to the scenario file's where they differ.
fn config_error(e: &ConfigError) -> ScenarioError {
    let path = match e.field {
        Field::TargetMean(i) => format!("targets[{i}].position"),
        Field::TargetCov(i) => format!("targets[{i}].prior_std"),
        other => other.to_string(),
    };
    let text = e.to_string();
    let reason = text
        .split_once(": ")
        .map(|(_, r)| r.to_string())
        .unwrap_or(text);
    ScenarioError::Invalid { path, reason }
}

#[cfg(test)]
mod tests {
    #[test]
    fn suspicious_starts_are_warned_about_and_the_builtins_have_none() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).unwrap().unwrap();
            assert_eq!(s.warnings(), Vec::<String>::new(), "{name}");
        }
        let mut s = Scenario::builtin("fig2").unwrap().unwrap();
        while s.robots.len() < 4 {
            s.robots.push(RobotFile {
                position: [-40.0 - s.robots.len() as f64, -40.0],
            });
        }
        s.robots[1].position = s.robots[0].position;
        s.robots[2].position = s.mission.sensing_zones[0].mean;
        s.mission.workspace = Some(crate::mission::WorkspaceFile {
            min: [-100.0, -100.0],
            max: [100.0, s.robots[3].position[1] - 1.0],
        });
        s.robots[0].position = s.targets[0].position;
        s.robots[1].position = [s.targets[0].position[0] + 0.1, s.targets[0].position[1]];
        let w = s.warnings().join("\n");
        assert!(
            w.contains("robots[2] starts 0.00 m from sensing_zones[0].mean"),
            "{w}"
        );
        assert!(w.contains("robots[3].position"), "{w}");
        assert!(w.contains("outside the workspace"), "{w}");
        assert!(
            w.contains("robots[0] and robots[1] start 0.10 m apart"),
            "{w}"
        );
        assert!(
            w.contains("robots[0] starts 0.00 m from targets[0], inside the standoff"),
            "{w}"
        );
    }

    use super::*;

    #[test]
    fn every_builtin_scenario_loads() {
        for (name, text) in BUILTIN {
            let s = Scenario::from_toml(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&s.name, name);
        }
    }

    fn fig3_with(from: &str, to: &str) -> Result<Scenario, ScenarioError> {
        let text = Scenario::builtin_text(DEFAULT_SCENARIO).unwrap();
        assert!(text.contains(from), "{from}");
        Scenario::from_toml(&text.replacen(from, to, 1))
    }

    #[test]
    fn a_type_error_names_the_field_path() {
        let e = fig3_with("delta = ", "delta = \"x\" #").unwrap_err();
        assert!(matches!(e, ScenarioError::Parse { .. }), "{e}");
        assert!(e.to_string().starts_with("comm_zones[0].delta: "), "{e}");
    }

    #[test]
    fn an_unknown_field_is_refused_with_its_path() {
        let e = fig3_with("w_control = ", "w_controll = 1.0\nw_control = ").unwrap_err();
        assert_eq!(
            e.to_string(),
            "w_controll: unknown field, did you mean `w_control`?"
        );
        let e = fig3_with("w_control = ", "u_max = 1.0\nw_control = ").unwrap_err();
        assert!(e.to_string().starts_with("u_max: moved"), "{e}");
        let text = Scenario::builtin_text(DEFAULT_SCENARIO).unwrap();
        let e = Scenario::from_toml(&format!("{text}\n[limits]\nsped = 1.0\n")).unwrap_err();
        assert!(
            e.to_string().starts_with("limits.sped: unknown field"),
            "{e}"
        );
    }

    #[test]
    fn a_value_error_from_the_planner_names_the_scenario_field() {
        let e = fig3_with("eps = 0.", "eps = 1.5 #").unwrap_err();
        assert_eq!(
            e,
            ScenarioError::Invalid {
                path: "comm_zones[0].eps".into(),
                reason: "out of range, need 0.5 < eps < 1".into()
            }
        );
        let e = fig3_with("dt = 0.1", "dt = 0.0001").unwrap_err();
        assert_eq!(e.to_string(), "dt: must be a whole number of milliseconds");
        let e = fig3_with("prior_std = [", "prior_std = [-1.0, ").unwrap_err();
        assert!(e.to_string().starts_with("targets[0].prior_std: "), "{e}");
    }

    #[test]
    fn circle_targets_start_moving_counter_clockwise() {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        for (i, t) in s.targets.iter().enumerate() {
            let TargetMotion::Circle { centre, speed } = t.motion else {
                panic!("fig3 targets circle");
            };
            let x = s.true_start_state(i);
            let r = Vector2::new(x[0] - centre[0], x[1] - centre[1]);
            let v = Vector2::new(x[2], x[3]);
            assert!((v.norm() - speed).abs() < 1e-12);
            assert!(r.x * v.y - r.y * v.x > 0.0, "counter-clockwise");
        }
    }
}
