//! `vigil solve PROBLEM.json`: one tick's problem, solved offline.
//!
//! The file format is documented in README.md ("vigil solve"). Every field is checked: a JSON
//! error names its path (`sensing_zones[0].cov`), a value error names the field and why.

use std::fmt;
use std::path::Path;
use std::time::Instant;

use hil_sim::mission::{self, matrix2, MissionFile};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use planner::model::{ConfigError, Field, TargetPrior};
use planner::problem::{ConstraintId, Problem, TargetTerm};
use planner::solver::{Settings, Solver, WorkBudget};
use planner::tick::zone_reports;
use serde::{Deserialize, Serialize};

/// The problem file: the mission's fields ([`MissionFile`], shared with scenario files) and
/// the tick's own, at the same top level.
#[derive(Debug)]
pub struct ProblemFile {
    /// dt, limits, weights, sensor, zones, solver settings.
    pub mission: MissionFile,
    /// Robots, targets and the solver's start.
    pub tick: TickFields,
}

/// The fields of a problem file that are not the mission's.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TickFields {
    pub robots: Vec<[f64; 2]>,
    /// Which robots' sensors work (default: all).
    #[serde(default)]
    pub sensor_ok: Option<Vec<bool>>,
    pub targets: Vec<TargetFile>,
    /// Commands to start from (default: zero).
    #[serde(default)]
    pub warm_start: Option<Vec<[f64; 2]>>,
    /// The velocity each robot has now (m/s), the u_prev of the acceleration bound (default:
    /// at rest).
    #[serde(default)]
    pub velocities: Option<Vec<[f64; 2]>>,
    /// Try a second start when a robot ends at rest (default true).
    #[serde(default)]
    pub second_start: Option<bool>,
    /// The solver's work budget per solve, in work units (`planner::solver::WorkBudget`;
    /// default: none, the iteration cap alone bounds the work).
    #[serde(default)]
    pub work_budget: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    pub mean: [f64; 2],
    pub cov: [[f64; 2]; 2],
}

/// Why a problem file was refused.
#[derive(Debug)]
pub enum ProblemError {
    Io(std::io::Error),
    /// JSON syntax or type error, with the path of the offending field.
    Parse {
        path: String,
        message: String,
    },
    /// A value the planner refuses.
    Invalid(ConfigError),
    /// A per-robot list whose length is not the number of robots.
    Length {
        field: &'static str,
        got: usize,
        expected: usize,
    },
    /// A value that is not finite in a field the planner config does not hold.
    NotFinite {
        field: String,
    },
    /// A mission field that a one-tick problem has no use for.
    Unused {
        field: &'static str,
    },
}

impl fmt::Display for ProblemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProblemError::Io(e) => write!(f, "cannot read the problem: {e}"),
            ProblemError::Parse { path, message } => write!(f, "{path}: {message}"),
            ProblemError::Invalid(e) => write!(f, "{e}"),
            ProblemError::Length {
                field,
                got,
                expected,
            } => {
                write!(
                    f,
                    "{field}: {got} entries, expected one per robot ({expected})"
                )
            }
            ProblemError::NotFinite { field } => write!(f, "{field}: not finite"),
            ProblemError::Unused { field } => {
                write!(f, "{field}: not used by a one-tick problem (no prediction)")
            }
        }
    }
}

impl std::error::Error for ProblemError {}

impl From<ConfigError> for ProblemError {
    fn from(e: ConfigError) -> Self {
        ProblemError::Invalid(e)
    }
}

/// Parses a problem from JSON text.
pub fn parse(text: &str) -> Result<ProblemFile, ProblemError> {
    let table: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(text).map_err(|e| ProblemError::Parse {
            path: "(file)".into(),
            message: e.to_string(),
        })?;
    let (mission, tick) = mission::split(table).map_err(|e| ProblemError::Parse {
        path: if e.path.is_empty() {
            "(file)".into()
        } else {
            e.path
        },
        message: e.reason,
    })?;
    Ok(ProblemFile { mission, tick })
}

/// A validated problem: the tick's problem, the warm start and the solver settings.
pub struct Validated {
    pub problem: Problem<f64>,
    pub warm: Vec<f64>,
    pub settings: Settings<f64>,
}

impl ProblemFile {
    /// Checks every field and builds the planner's problem.
    pub fn validate(&self) -> Result<Validated, ProblemError> {
        let m = &self.mission;
        let t = &self.tick;
        if m.motion_model.is_some() {
            return Err(ProblemError::Unused {
                field: "motion_model",
            });
        }
        let n = t.robots.len();
        let priors = t.targets.iter().map(|t| {
            let mut cov = Matrix4::identity();
            cov.fixed_view_mut::<2, 2>(0, 0).copy_from(&matrix2(&t.cov));
            TargetPrior {
                mean: Vector4::new(t.mean[0], t.mean[1], 0.0, 0.0),
                cov,
            }
        });
        // A one-tick problem adds q once (no prediction): no process noise unless set.
        let cfg = m.config(n, priors, 0.0)?;
        let positions: Vec<Vector2<f64>> =
            t.robots.iter().map(|r| Vector2::new(r[0], r[1])).collect();
        for (i, r) in t.robots.iter().enumerate() {
            if !(r[0].is_finite() && r[1].is_finite()) {
                return Err(ProblemError::NotFinite {
                    field: format!("robots[{i}]"),
                });
            }
        }
        let mut mask = u32::MAX;
        if let Some(ok) = &t.sensor_ok {
            if ok.len() != n {
                return Err(ProblemError::Length {
                    field: "sensor_ok",
                    got: ok.len(),
                    expected: n,
                });
            }
            mask = ok
                .iter()
                .enumerate()
                .filter(|(_, &b)| b)
                .fold(0, |m, (i, _)| m | (1 << i));
        }
        let q = Matrix2::identity() * cfg.process_noise;
        let terms: Vec<TargetTerm<f64>> = t
            .targets
            .iter()
            .map(|t| TargetTerm::new(Vector2::new(t.mean[0], t.mean[1]), matrix2(&t.cov) + q))
            .collect::<Option<_>>()
            .ok_or(ConfigError::new(
                Field::TargetCov(0),
                planner::model::Reason::NotPositiveDefinite,
            ))?;
        let mut warm = vec![0.0; 2 * n];
        if let Some(w) = &t.warm_start {
            if w.len() != n {
                return Err(ProblemError::Length {
                    field: "warm_start",
                    got: w.len(),
                    expected: n,
                });
            }
            for (i, c) in w.iter().enumerate() {
                if !(c[0].is_finite() && c[1].is_finite()) {
                    return Err(ProblemError::NotFinite {
                        field: format!("warm_start[{i}]"),
                    });
                }
                warm[2 * i] = c[0];
                warm[2 * i + 1] = c[1];
            }
        }
        let mut velocities = vec![Vector2::zeros(); n];
        if let Some(v) = &t.velocities {
            if v.len() != n {
                return Err(ProblemError::Length {
                    field: "velocities",
                    got: v.len(),
                    expected: n,
                });
            }
            for (i, c) in v.iter().enumerate() {
                if !(c[0].is_finite() && c[1].is_finite()) {
                    return Err(ProblemError::NotFinite {
                        field: format!("velocities[{i}]"),
                    });
                }
                velocities[i] = Vector2::from(*c);
            }
        }
        let mut problem = Problem::new(&cfg, &positions, mask, &terms);
        problem.set_velocities(&velocities);
        let settings = Settings {
            tolerance: cfg.solver.effective_tolerance(),
            max_iterations: cfg.solver.max_iterations,
            second_start: t.second_start.unwrap_or(true),
            work_budget: t
                .work_budget
                .map_or(WorkBudget::UNLIMITED, |units| WorkBudget { units }),
            screening: !cfg.limits.is_paper(),
            fast_warm: !cfg.limits.is_paper(),
            // The floor rules as the planner has them in f64: under every limits but the paper's.
            floor_rules: !cfg.limits.is_paper(),
            ..Settings::default()
        };
        Ok(Validated {
            problem,
            warm,
            settings,
        })
    }
}

/// One constraint in the output.
#[derive(Debug, Serialize, Deserialize)]
pub struct ConstraintOut {
    /// `sensing`, `standoff`, `speed`, `accel`, `comm` or `separation`.
    pub kind: String,
    /// The robots involved: `[robot]` for sensing, standoff, speed and accel,
    /// `[robot, neighbour]` for comm, `[a, b]` for separation.
    pub robots: Vec<u8>,
    /// The zone index, for sensing and comm; the target's, for standoff.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub zone: Option<u8>,
    /// ≥ 0 means satisfied (m; m² for separation; a fraction of the disc's squared radius for
    /// speed and accel: 1 − ‖u − c‖²/R²).
    pub value: f64,
}

/// Per robot and zone: margin and Lemma-1 probability bound.
#[derive(Debug, Serialize, Deserialize)]
pub struct RiskOut {
    pub robot: usize,
    /// `sensing` or `comm`.
    pub kind: String,
    pub zone: usize,
    pub margin: f64,
    pub probability_bound: f64,
}

/// The `vigil solve` output.
#[derive(Debug, Serialize, Deserialize)]
pub struct SolveOutput {
    pub commands: Vec<[f64; 2]>,
    pub objective: f64,
    pub status: String,
    pub iterations: u16,
    /// Work units used (`planner::solver::WorkBudget`), of all the solves of a second start.
    pub work: u32,
    pub kkt_residual: f64,
    pub constraints: Vec<ConstraintOut>,
    /// Posterior position trace per target after the planned measurement (m²).
    pub traces: Vec<f64>,
    pub risk: Vec<RiskOut>,
    pub solve_time_us: f64,
}

/// Solves a validated problem.
pub fn solve(v: &Validated) -> Result<SolveOutput, planner::solver::SolveError> {
    let mut solver = Solver::<f64>::new();
    let start = Instant::now();
    let sol = solver.solve(&v.problem, &v.warm, &v.settings)?;
    let solve_time_us = start.elapsed().as_secs_f64() * 1e6;
    let p = &v.problem;
    let n = p.n_vars();
    let u = &sol.commands[..n];
    let mut constraints = Vec::new();
    p.for_each_constraint(u, |id, value| {
        let (kind, robots, zone) = match id {
            ConstraintId::Sensing { robot, zone } => ("sensing", vec![robot], Some(zone)),
            ConstraintId::Comm {
                robot,
                zone,
                neighbour,
            } => ("comm", vec![robot, neighbour], Some(zone)),
            ConstraintId::Standoff { robot, target } => ("standoff", vec![robot], Some(target)),
            ConstraintId::Speed { robot } => ("speed", vec![robot], None),
            ConstraintId::Accel { robot } => ("accel", vec![robot], None),
            ConstraintId::Separation { a, b } => ("separation", vec![a, b], None),
        };
        constraints.push(ConstraintOut {
            kind: kind.into(),
            robots,
            zone,
            value,
        });
    });
    let mut traces = vec![0.0; p.targets.len()];
    p.target_traces(u, &mut traces);
    let mut risk = Vec::new();
    for (i, row) in zone_reports(p, u).iter().enumerate() {
        for (l, r) in row.iter().take(p.sensing.len()).enumerate() {
            risk.push(RiskOut {
                robot: i,
                kind: "sensing".into(),
                zone: l,
                margin: r.margin,
                probability_bound: r.probability_bound,
            });
        }
        for (k, r) in row
            .iter()
            .skip(p.sensing.len())
            .take(p.comm.len())
            .enumerate()
        {
            risk.push(RiskOut {
                robot: i,
                kind: "comm".into(),
                zone: k,
                margin: r.margin,
                probability_bound: r.probability_bound,
            });
        }
    }
    Ok(SolveOutput {
        commands: (0..p.n_robots).map(|i| [u[2 * i], u[2 * i + 1]]).collect(),
        objective: sol.objective,
        status: planner::tick::reported_status(&v.problem, sol.status, &sol.commands[..n])
            .as_str()
            .into(),
        iterations: sol.iterations,
        work: sol.work,
        kkt_residual: sol.kkt_residual,
        constraints,
        traces,
        risk,
        solve_time_us,
    })
}

/// The exit code of `vigil solve` when the problem is infeasible (the output is printed).
pub const EXIT_INFEASIBLE: u8 = 3;

/// Reads (`-`: from standard input), validates and solves a problem file.
pub fn run(path: &Path) -> Result<SolveOutput, Box<dyn std::error::Error>> {
    let text = if path == Path::new("-") {
        std::io::read_to_string(std::io::stdin()).map_err(ProblemError::Io)?
    } else {
        std::fs::read_to_string(path).map_err(ProblemError::Io)?
    };
    let v = parse(&text)?.validate()?;
    Ok(solve(&v)?)
}
