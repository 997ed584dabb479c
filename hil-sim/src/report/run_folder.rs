//! A run folder read back for its figures (`vigil plot RUN`): `scenario.toml` (the scenario as
//! run), `run.json` (or `summary.json`: the seed, planner, link), `ticks.csv` and
//! `targets.csv`, read row by row into [`Snapshots`] (a long run is decimated as a run's own
//! figures are), within an optional time range. The zones' truth is the scenario's world for
//! the seed ([`World::new`]); c* is recomputed from the logged positions (eq. 6;
//! [`crate::world::c_star_among`]), a robot counts as hit when the link was lost (`link_ok` 0)
//! or it stood in a true sensing disc. A folder whose run was cut short (a crash) reads up to
//! its last whole tick.

use std::fmt;
use std::fs::File;
use std::path::{Path, PathBuf};

use nalgebra::Vector2;

use crate::report::plot::{PlotRobot, PlotRun, PlotTarget, PlotTick};
use crate::report::stream::Snapshots;
use crate::risk::baseline::PlannerKind;
use crate::scenario::{Scenario, ScenarioError};
use crate::world::{c_star_among, World};

/// Why a run folder cannot be read: the file and, for a bad value, the row and column.
#[derive(Debug)]
pub enum FolderError {
    /// A file the figures need is missing or unreadable.
    Missing {
        /// The file.
        file: PathBuf,
        /// The reason.
        reason: String,
    },
    /// A value that does not parse.
    Bad {
        /// The file.
        file: PathBuf,
        /// Its line (1-based), 0 for a JSON file.
        line: u64,
        /// The column or field.
        field: String,
        /// The reason.
        reason: String,
    },
    /// `scenario.toml` is not a valid scenario.
    Scenario(ScenarioError),
    /// `--from` after `--to`, or a bound not finite.
    Range(String),
}

impl fmt::Display for FolderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FolderError::Missing { file, reason } => write!(f, "{}: {reason}", file.display()),
            FolderError::Bad {
                file,
                line,
                field,
                reason,
            } if *line > 0 => write!(f, "{}: line {line}: {field}: {reason}", file.display()),
            FolderError::Bad {
                file,
                field,
                reason,
                ..
            } => write!(f, "{}: {field}: {reason}", file.display()),
            FolderError::Scenario(e) => write!(f, "scenario.toml: {e}"),
            FolderError::Range(r) => f.write_str(r),
        }
    }
}

impl std::error::Error for FolderError {}

/// The times (s) a figure covers: `from ≤ t ≤ to`, each side open when `None`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimeRange {
    /// From (s).
    pub from: Option<f64>,
    /// To (s).
    pub to: Option<f64>,
}

impl TimeRange {
    /// Checks the bounds: finite, `from ≤ to`.
    pub fn check(self) -> Result<TimeRange, FolderError> {
        for (name, v) in [("--from", self.from), ("--to", self.to)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(FolderError::Range(format!("{name}: not a finite time")));
            }
        }
        if let (Some(a), Some(b)) = (self.from, self.to) {
            if a > b {
                return Err(FolderError::Range(format!("--from {a} is after --to {b}")));
            }
        }
        Ok(self)
    }

    fn holds(self, t: f64) -> bool {
        self.from.is_none_or(|a| t >= a - 1e-9) && self.to.is_none_or(|b| t <= b + 1e-9)
    }
}

/// A run folder, opened: its scenario and the run's identity.
#[derive(Debug, Clone)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The scenario as run (`scenario.toml`).
    pub scenario: Scenario,
    /// The scenario's name as run.
    pub name: String,
    /// The seed.
    pub seed: u64,
    /// The planner variant.
    pub planner: PlannerKind,
    /// The link's name.
    pub link: String,
}

fn missing(file: &Path, e: impl fmt::Display) -> FolderError {
    FolderError::Missing {
        file: file.to_path_buf(),
        reason: e.to_string(),
    }
}

fn bad(file: &Path, line: u64, field: &str, reason: impl fmt::Display) -> FolderError {
    FolderError::Bad {
        file: file.to_path_buf(),
        line,
        field: field.to_string(),
        reason: reason.to_string(),
    }
}

impl RunFolder {
    /// Opens `dir`: reads `scenario.toml` and `run.json` (or, without it, `summary.json`).
    pub fn open(dir: &Path) -> Result<RunFolder, FolderError> {
        let toml = dir.join("scenario.toml");
        let text = std::fs::read_to_string(&toml).map_err(|e| missing(&toml, e))?;
        let scenario = Scenario::from_toml(&text).map_err(FolderError::Scenario)?;
        let (file, v) = ["run.json", "summary.json"]
            .iter()
            .map(|f| dir.join(f))
            .find_map(|f| {
                let text = std::fs::read_to_string(&f).ok()?;
                Some((f, text))
            })
            .ok_or_else(|| missing(&dir.join("run.json"), "neither run.json nor summary.json"))?;
        let v: serde_json::Value =
            serde_json::from_str(&v).map_err(|e| bad(&file, 0, "(the file)", e))?;
        let text_field = |k: &str| {
            v.get(k)
                .and_then(serde_json::Value::as_str)
                .map(str::to_string)
                .ok_or_else(|| bad(&file, 0, k, "missing or not a string"))
        };
        let seed = v
            .get("seed")
            .and_then(serde_json::Value::as_u64)
            .ok_or_else(|| bad(&file, 0, "seed", "missing or not a whole number"))?;
        let planner = text_field("planner")?
            .parse::<PlannerKind>()
            .map_err(|e| bad(&file, 0, "planner", e))?;
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            name: text_field("scenario")?,
            link: text_field("link")?,
            scenario,
            seed,
            planner,
        })
    }

    /// The run's ticks within `range` as the figures draw them (decimated like a run's own
    /// figures beyond [`Snapshots::CAP`] ticks).
    pub fn read(&self, range: TimeRange) -> Result<PlotRun<'_>, FolderError> {
        let range = range.check()?;
        let s = &self.scenario;
        let world = World::new(s, self.seed);
        let (n_robots, n_targets) = (s.robots.len(), s.targets.len());
        let mut robots = Rows::open(
            &self.dir.join("ticks.csv"),
            &["tick", "t", "robot", "x", "y", "link_ok"],
        )?;
        let mut targets = Rows::open(
            &self.dir.join("targets.csv"),
            &["tick", "target", "x_true", "y_true", "trace"],
        )?;
        let mut snaps = Snapshots::new();
        let mut count = 0usize;
        while let Some(first) = robots.peek_tick()? {
            let (mut rs, mut time) = (Vec::with_capacity(n_robots), 0.0);
            while robots.peek_tick()? == Some(first) {
                let row = robots.next_row()?;
                time = row[1];
                let x = Vector2::new(row[3], row[4]);
                let inside = world.sensing_zones.iter().any(|z| z.damages(&x));
                rs.push((x, row[5] == 0.0 || inside));
            }
            let mut gs = Vec::with_capacity(n_targets);
            while targets.peek_tick()? == Some(first) {
                let row = targets.next_row()?;
                gs.push(PlotTarget {
                    truth: Vector2::new(row[2], row[3]),
                    trace: row[4],
                });
            }
            // A run cut short may end on a tick with some of its rows: not drawn.
            if rs.len() != n_robots || gs.len() != n_targets {
                break;
            }
            if range.to.is_some_and(|b| time > b + 1e-9) {
                break;
            }
            if !range.holds(time) {
                continue;
            }
            let positions = rs.iter().map(|(p, _)| *p);
            let robots = (0..n_robots)
                .map(|i| PlotRobot {
                    position: rs[i].0,
                    hit: rs[i].1,
                    c_star: c_star_among(positions.clone(), i, s.mission.comm_range),
                })
                .collect();
            snaps.push_drawn(PlotTick {
                tick: first,
                time,
                robots,
                targets: gs,
            });
            count += 1;
        }
        Ok(PlotRun {
            scenario: s,
            name: self.name.clone(),
            planner: self.planner,
            seed: self.seed,
            link: self.link.clone(),
            dt: s.mission.dt,
            ticks: snaps.ticks(),
            ticks_run: count,
            sensing: world.sensing_zones.clone(),
            comm: world.comm_zones.clone(),
        })
    }
}

/// A CSV file read row by row: the named columns of each row as numbers (an empty cell is
/// NaN), the first being the tick.
struct Rows {
    file: PathBuf,
    reader: csv::Reader<File>,
    columns: Vec<(usize, &'static str)>,
    next: Option<(u64, Vec<f64>)>,
    done: bool,
}

impl Rows {
    fn open(file: &Path, names: &[&'static str]) -> Result<Rows, FolderError> {
        let mut reader = csv::ReaderBuilder::new()
            .flexible(false)
            .from_path(file)
            .map_err(|e| missing(file, e))?;
        let header = reader
            .headers()
            .map_err(|e| bad(file, 1, "(header)", e))?
            .clone();
        let columns = names
            .iter()
            .map(|&n| {
                header
                    .iter()
                    .position(|h| h == n)
                    .map(|i| (i, n))
                    .ok_or_else(|| bad(file, 1, n, "no such column"))
            })
            .collect::<Result<_, _>>()?;
        Ok(Rows {
            file: file.to_path_buf(),
            reader,
            columns,
            next: None,
            done: false,
        })
    }

    /// The next row's tick, without taking it; `None` at the end (or at a cut-off last row).
    fn peek_tick(&mut self) -> Result<Option<u32>, FolderError> {
        if self.next.is_none() && !self.done {
            let mut rec = csv::StringRecord::new();
            match self.reader.read_record(&mut rec) {
                Ok(true) => {
                    let line = rec.position().map_or(0, csv::Position::line);
                    let mut row = Vec::with_capacity(self.columns.len());
                    for &(i, name) in &self.columns {
                        let cell = rec.get(i).unwrap_or("");
                        let v = if cell.is_empty() {
                            f64::NAN
                        } else {
                            cell.parse::<f64>()
                                .map_err(|e| bad(&self.file, line, name, e))?
                        };
                        row.push(v);
                    }
                    self.next = Some((line, row));
                }
                Ok(false) => self.done = true,
                // A last row cut off mid-way by a crash ends the read (the prefix is drawn);
                // a bad row with rows after it is an error.
                Err(e) => {
                    let line = e.position().map_or(0, csv::Position::line);
                    if matches!(self.reader.read_record(&mut rec), Ok(true)) {
                        return Err(bad(&self.file, line, "(row)", e));
                    }
                    self.done = true;
                }
            }
        }
        match &self.next {
            None => Ok(None),
            Some((line, row)) => {
                let t = row[0];
                if t.is_finite() && t >= 0.0 && t <= f64::from(u32::MAX) && t.fract() == 0.0 {
                    #[allow(
                        clippy::cast_possible_truncation,
                        clippy::cast_sign_loss,
                        reason = "a whole number within u32, checked above"
                    )]
                    Ok(Some(t as u32))
                } else {
                    Err(bad(&self.file, *line, "tick", "not a tick index"))
                }
            }
        }
    }

    fn next_row(&mut self) -> Result<Vec<f64>, FolderError> {
        self.peek_tick()?;
        self.next
            .take()
            .map(|(_, r)| r)
            .ok_or_else(|| bad(&self.file, 0, "(rows)", "ended early"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::inproc::InProcLink;
    use crate::report::stream::WriterOptions;
    use crate::session::{run, RunOptions};

    #[test]
    fn a_folder_reads_back_the_ticks_the_run_drew() {
        // fig2 without its zone constraints: the robots drive through the sensing disc.
        let s = Scenario::builtin("fig2").unwrap().unwrap();
        let mut opts = RunOptions::for_scenario(&s);
        opts.ticks = 250;
        opts.planner = PlannerKind::RiskNeutral;
        let log = run(&s, &mut InProcLink::<f64>::new(), &opts, &mut |_| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        crate::report::stream::write_log(dir.path(), &log, &s, WriterOptions::default()).unwrap();
        std::fs::write(
            dir.path().join("scenario.toml"),
            Scenario::builtin_text("fig2").unwrap(),
        )
        .unwrap();
        let folder = RunFolder::open(dir.path()).unwrap();
        assert_eq!((folder.seed, folder.planner), (log.seed, log.planner));
        let read = folder.read(TimeRange::default()).unwrap();
        let kept = PlotRun::of_log(&log, &s);
        assert_eq!(read.ticks.len(), 250);
        assert_eq!(read.sensing, kept.sensing);
        assert_eq!(read.comm, kept.comm);
        let mut hits = 0;
        for (a, b) in read.ticks.iter().zip(&kept.ticks) {
            assert_eq!(a.tick, b.tick);
            for (r, q) in a.robots.iter().zip(&b.robots) {
                // Positions are logged to 0.1 mm; c* follows them.
                assert!((r.position - q.position).norm() < 1e-4);
                assert!(
                    (r.c_star - q.c_star).abs() < 3e-4,
                    "{} {}",
                    r.c_star,
                    q.c_star
                );
                assert_eq!(r.hit, q.hit, "tick {}", a.tick);
                hits += usize::from(r.hit);
            }
            for (g, h) in a.targets.iter().zip(&b.targets) {
                assert!((g.truth - h.truth).norm() < 1e-4);
                assert!(g.trace.is_nan() && h.trace.is_nan() || (g.trace - h.trace).abs() < 1e-5);
            }
        }
        // Ticks inside the disc: the hit flags are exercised.
        assert!(hits > 0);
        // A range.
        let part = folder
            .read(TimeRange {
                from: Some(2.0),
                to: Some(3.0),
            })
            .unwrap();
        assert_eq!(part.ticks.len(), 11);
        assert_eq!(part.ticks[0].tick, 20);
    }
}
