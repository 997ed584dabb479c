//! A run's outputs written as it goes ([`RunWriter`], an [`Observer`] of
//! [`crate::session::run_observed`]): memory stays flat whatever the number of ticks, and a run
//! that dies leaves a valid prefix of every file.
//!
//! - `ticks.csv`, `targets.csv`, `events.csv`, `zones.csv` (each zone's belief, the host
//!   mirror's, beside its true centre): a tick's rows are formatted into the writer's
//!   buffer (1 MiB) and the buffer goes to the file, whole rows only, every
//!   [`FLUSH_TICKS`] ticks or [`FLUSH_AFTER`] of wall time, whichever comes first, and at the
//!   end. A crash loses at most those last ticks and never leaves half a row.
//! - `run.mcap` ([`crate::report::foxglove`]): compressed chunks, closed at least every second.
//! - `summary.json`: from [`SummaryAcc`], the running figures, at the end (also after Ctrl-C or
//!   a failed tick: the figures of the ticks that ran).
//! - `trajectories.png`, `trace.png` (and `.svg`), `belief.png` ([`crate::report::belief_plot`]): from [`Snapshots`], at most [`Snapshots::CAP`] (4096) ticks
//!   (every tick of a run up to that long; beyond, every k-th, k doubling), at the end.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::link::LinkKind;
use crate::report::belief_plot;
use crate::report::foxglove::McapOut;
use crate::report::live::LiveServer;
use crate::report::output::{instructions, Summary, SummaryAcc};
use crate::report::plot::{self, PlotRun, PlotTick};
use crate::scenario::Scenario;
use crate::session::{Event, Exchange, Observer, RunLog, RunStart, TickRecord, ZoneRecord};

/// The CSV buffers go to their files at least every this many ticks.
pub const FLUSH_TICKS: u32 = 64;
/// … and at least this often (wall time).
pub const FLUSH_AFTER: Duration = Duration::from_millis(50);

/// The ticks a long run's figures are drawn from: every tick up to [`Self::CAP`]; when full,
/// every second one kept is dropped and only every 2k-th tick is kept from then on. The last
/// tick is always drawn (the robots' final positions).
#[derive(Debug, Clone, Default)]
pub struct Snapshots {
    kept: Vec<PlotTick>,
    every: u32,
    last: Option<PlotTick>,
}

impl Snapshots {
    /// Ticks kept at most (a 4-robot, 2-target [`PlotTick`] is 64 + 4·32 + 2·24 = 240 bytes by
    /// `size_of`, plus two allocations: under 1.5 MiB).
    pub const CAP: usize = 4096;

    /// None yet.
    pub fn new() -> Snapshots {
        Snapshots {
            every: 1,
            ..Snapshots::default()
        }
    }

    /// Sees a tick; keeps what the figures draw of it if it falls on the current stride.
    pub fn push(&mut self, t: &TickRecord) {
        self.push_drawn(PlotTick::from(t));
    }

    /// Sees a drawn tick (ticks in increasing order); keeps it if it falls on the current
    /// stride.
    pub fn push_drawn(&mut self, t: PlotTick) {
        if t.tick.is_multiple_of(self.every) {
            if self.kept.len() == Self::CAP {
                self.every *= 2;
                let every = self.every;
                self.kept.retain(|k| k.tick.is_multiple_of(every));
            }
            if t.tick.is_multiple_of(self.every) {
                self.kept.push(t.clone());
            }
        }
        self.last = Some(t);
    }

    /// The stride: every how many ticks one is kept.
    pub fn every(&self) -> u32 {
        self.every
    }

    /// The ticks to draw (the kept ones and the last one), in order.
    pub fn ticks(&self) -> Vec<PlotTick> {
        let mut v = self.kept.clone();
        if let Some(l) = &self.last {
            if v.last().is_none_or(|k| k.tick != l.tick) {
                v.push(l.clone());
            }
        }
        v
    }
}

/// What [`RunWriter`] writes besides the CSVs and summary.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Draw `trajectories.png`, `trace.png` and `belief.png` (`--no-plots`: not).
    pub plots: bool,
    /// Write `run.mcap`.
    pub mcap: bool,
    /// The run's identity, stored in `run.mcap`'s `vigil` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// `run.mcap`'s messages also served live (`--live`; needs `mcap`).
    pub live: Option<Arc<LiveServer>>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            plots: true,
            mcap: true,
            metadata: BTreeMap::new(),
            live: None,
        }
    }
}

/// The files of a run being written.
struct Open {
    ticks: csv::Writer<File>,
    targets: csv::Writer<File>,
    events: csv::Writer<File>,
    zones: csv::Writer<File>,
    mcap: Option<McapOut<BufWriter<File>>>,
    summary: SummaryAcc,
    snapshots: Snapshots,
    /// Each tick whose zone beliefs differ from the tick before (the first tick's too), for
    /// `belief.png`: one per attack that moved a belief, so a handful per run.
    beliefs: Vec<(f64, Vec<ZoneRecord>)>,
    link: LinkKind,
    n_sensing: usize,
    n_comm: usize,
    since_flush: u32,
    last_flush: Instant,
}

/// Writes a run's outputs into a folder as the run goes (module docs).
pub struct RunWriter<'a> {
    dir: PathBuf,
    s: &'a Scenario,
    options: WriterOptions,
    open: Option<Open>,
}

fn csv_err(e: csv::Error) -> String {
    e.to_string()
}

fn writer(path: &Path) -> Result<csv::Writer<File>, String> {
    csv::WriterBuilder::new()
        .buffer_capacity(1 << 20)
        .from_path(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

impl<'a> RunWriter<'a> {
    /// A writer into `dir` (created when the run starts) for a run of `s`.
    pub fn new(dir: &Path, s: &'a Scenario, options: WriterOptions) -> RunWriter<'a> {
        RunWriter {
            dir: dir.to_path_buf(),
            s,
            options,
            open: None,
        }
    }

    /// Ticks written so far.
    pub fn ticks(&self) -> usize {
        self.open.as_ref().map_or(0, |o| o.summary.ticks())
    }

    /// Ends the files: the CSVs flushed, `run.mcap` closed (summary and footer), then
    /// `summary.json` and the figures of the ticks written, with the counters of `end` (the log
    /// of the run; its ticks are not read). Returns the summary.
    pub fn finish(self, end: &RunLog) -> io::Result<Summary> {
        let Some(mut o) = self.open else {
            return Err(io::Error::other("the run never started"));
        };
        for w in [&mut o.ticks, &mut o.targets, &mut o.events, &mut o.zones] {
            w.flush()?;
        }
        if let Some(m) = o.mcap.take() {
            m.finish().map_err(io::Error::other)?;
        }
        let summary = o.summary.finish(end);
        fs::write(self.dir.join("summary.json"), summary.to_json() + "\n")?;
        if self.options.plots {
            let run = PlotRun {
                ticks: o.snapshots.ticks(),
                ticks_run: o.summary.ticks(),
                ..PlotRun::head(end, self.s)
            };
            let plot_err = |e: Box<dyn std::error::Error>| io::Error::other(e.to_string());
            plot::trajectories_of(&self.dir.join("trajectories.png"), &run).map_err(plot_err)?;
            plot::traces_of(&self.dir.join("trace.png"), &run).map_err(plot_err)?;
            belief_plot::belief_of(
                &self.dir.join("belief.png"),
                &end.scenario,
                end.seed,
                &o.beliefs,
            )
            .map_err(plot_err)?;
        }
        Ok(summary)
    }

    fn write_rows(o: &mut Open, t: &TickRecord, events: &[Event]) -> Result<(), csv::Error> {
        for (i, r) in t.robots.iter().enumerate() {
            let risk = t.risk.get(i).cloned().unwrap_or_default();
            let p = |v: Option<&f64>| v.map_or_else(String::new, |p| format!("{p:.4e}"));
            let fixed = [
                t.tick.to_string(),
                format!("{:.1}", t.time),
                i.to_string(),
                format!("{:.4}", r.position.x),
                format!("{:.4}", r.position.y),
                format!("{:.3}", r.applied[0]),
                format!("{:.3}", r.applied[1]),
                u8::from(r.sensor_ok).to_string(),
                u8::from(!r.jammed).to_string(),
                t.answer.as_str().to_string(),
                instructions(o.link, t).map_or_else(String::new, |n| n.to_string()),
            ];
            o.ticks.write_record(
                fixed
                    .into_iter()
                    .chain((0..o.n_sensing).map(|l| p(risk.sensing.get(l))))
                    .chain((0..o.n_comm).map(|k| p(risk.comm.get(k)))),
            )?;
        }
        for (j, g) in t.targets.iter().enumerate() {
            o.targets.write_record([
                t.tick.to_string(),
                j.to_string(),
                format!("{:.4}", g.truth.x),
                format!("{:.4}", g.truth.y),
                format!("{:.4}", g.estimate.x),
                format!("{:.4}", g.estimate.y),
                if g.trace.is_finite() {
                    format!("{:.6}", g.trace)
                } else {
                    String::new()
                },
            ])?;
        }
        if o.beliefs.last().is_none_or(|(_, last)| last != &t.zones) {
            o.beliefs.push((t.time, t.zones.clone()));
        }
        for z in &t.zones {
            let c = z.covariance;
            o.zones.write_record([
                t.tick.to_string(),
                (if z.comm { "comm" } else { "sensing" }).to_string(),
                z.index.to_string(),
                format!("{:.4}", z.mean.x),
                format!("{:.4}", z.mean.y),
                format!("{:.4e}", c[0][0]),
                format!("{:.4e}", c[0][1]),
                format!("{:.4e}", c[1][1]),
                format!("{:.4}", z.truth.x),
                format!("{:.4}", z.truth.y),
            ])?;
        }
        for e in events {
            o.events.write_record([
                e.tick.to_string(),
                e.robot.to_string(),
                e.kind.as_str().to_string(),
                e.detail.clone(),
            ])?;
        }
        Ok(())
    }
}

impl Observer for RunWriter<'_> {
    fn start(&mut self, start: &RunStart<'_>) -> Result<(), String> {
        let dir = &self.dir;
        fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let (n_sensing, n_comm) = (
            self.s.mission.sensing_zones.len(),
            self.s.mission.comm_zones.len(),
        );
        let mut ticks = writer(&dir.join("ticks.csv"))?;
        let header = [
            "tick",
            "t",
            "robot",
            "x",
            "y",
            "ux",
            "uy",
            "sensor_ok",
            "link_ok",
            "status",
            "instructions",
        ];
        ticks
            .write_record(
                header
                    .into_iter()
                    .map(String::from)
                    .chain((0..n_sensing).map(|l| format!("p_sensing_{l}")))
                    .chain((0..n_comm).map(|k| format!("p_jam_{k}"))),
            )
            .map_err(csv_err)?;
        let mut targets = writer(&dir.join("targets.csv"))?;
        targets
            .write_record([
                "tick", "target", "x_true", "y_true", "x_est", "y_est", "trace",
            ])
            .map_err(csv_err)?;
        let mut events = writer(&dir.join("events.csv"))?;
        events
            .write_record(["tick", "robot", "event", "detail"])
            .map_err(csv_err)?;
        let mut zones = writer(&dir.join("zones.csv"))?;
        zones
            .write_record([
                "tick", "kind", "zone", "x_mean", "y_mean", "cov_xx", "cov_xy", "cov_yy", "x_true",
                "y_true",
            ])
            .map_err(csv_err)?;
        for w in [&mut ticks, &mut targets, &mut events, &mut zones] {
            w.flush().map_err(|e| e.to_string())?;
        }
        let mcap = if self.options.mcap {
            let path = dir.join("run.mcap");
            let file = File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            Some(McapOut::with_live(
                BufWriter::with_capacity(1 << 16, file),
                self.s,
                start,
                &self.options.metadata,
                self.options.live.clone(),
            )?)
        } else {
            None
        };
        self.open = Some(Open {
            ticks,
            targets,
            events,
            zones,
            mcap,
            summary: SummaryAcc::new(self.s, start),
            snapshots: Snapshots::new(),
            beliefs: Vec::new(),
            link: start.link,
            n_sensing,
            n_comm,
            since_flush: 0,
            last_flush: Instant::now(),
        });
        Ok(())
    }

    fn tick(&mut self, t: &TickRecord, _: &Exchange, events: &[Event]) -> Result<(), String> {
        self.push(t, events)
    }
}

impl RunWriter<'_> {
    /// Writes a tick and its events (what [`Observer::tick`] does).
    pub fn push(&mut self, t: &TickRecord, events: &[Event]) -> Result<(), String> {
        let Some(o) = self.open.as_mut() else {
            return Err("a tick before the run started".into());
        };
        Self::write_rows(o, t, events).map_err(csv_err)?;
        o.since_flush += 1;
        if o.since_flush >= FLUSH_TICKS || o.last_flush.elapsed() >= FLUSH_AFTER {
            for w in [&mut o.ticks, &mut o.targets, &mut o.events, &mut o.zones] {
                w.flush().map_err(|e| e.to_string())?;
            }
            o.since_flush = 0;
            o.last_flush = Instant::now();
        }
        if let Some(m) = o.mcap.as_mut() {
            m.tick(t, events)?;
        }
        o.summary.push(t, events);
        o.snapshots.push(t);
        Ok(())
    }
}

/// Writes every output of a finished run whose log keeps its ticks ([`crate::session::run`])
/// into `dir`, through the same [`RunWriter`] as a streamed run; returns the summary.
pub fn write_log(
    dir: &Path,
    log: &RunLog,
    s: &Scenario,
    options: WriterOptions,
) -> io::Result<Summary> {
    let mut w = RunWriter::new(dir, s, options);
    let start = RunStart {
        scenario: &log.scenario,
        seed: log.seed,
        link: log.link,
        planner: log.planner,
        dt: log.dt,
        ticks_planned: crate::report::count_u32(log.ticks.len()),
        world: &log.world,
        planner_features: log.planner_features,
        planned_without: &log.planned_without,
    };
    w.start(&start).map_err(io::Error::other)?;
    // The events in tick order, handed out with their tick.
    let mut events = log.events.as_slice();
    for t in &log.ticks {
        let n = events.iter().take_while(|e| e.tick <= t.tick).count();
        let (now, rest) = events.split_at(n);
        events = rest;
        w.push(t, now).map_err(io::Error::other)?;
    }
    w.finish(log)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::inproc::InProcLink;
    use crate::scenario::DEFAULT_SCENARIO;
    use crate::session::{run, run_observed, RunOptions};

    fn fig3(ticks: u32) -> (Scenario, RunOptions) {
        let s = Scenario::builtin(DEFAULT_SCENARIO).unwrap().unwrap();
        let mut opts = RunOptions::for_scenario(&s);
        opts.ticks = ticks;
        (s, opts)
    }

    /// Without the wall-clock figures, which differ from run to run.
    fn timeless(s: &Summary) -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_str(&s.to_json()).unwrap();
        for k in [
            "wall_s",
            "ticks_per_s",
            "speed_vs_real_time",
            "tick_cost",
            "round_trip_us",
        ] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    }

    #[test]
    fn a_streamed_run_writes_what_a_kept_log_does() {
        let (s, opts) = fig3(120);
        let dir = tempfile::tempdir().unwrap();
        let log = run(&s, &mut InProcLink::<f64>::new(), &opts, &mut |_| {}).unwrap();
        let kept = write_log(&dir.path().join("kept"), &log, &s, WriterOptions::default()).unwrap();
        let mut w = RunWriter::new(&dir.path().join("streamed"), &s, WriterOptions::default());
        let mut link = InProcLink::<f64>::new();
        let (end, failed) = run_observed(&s, &mut link, &opts, &mut |_| {}, &mut w, None).unwrap();
        assert!(failed.is_none() && !end.interrupted && end.ticks.is_empty());
        assert_eq!(w.ticks(), 120);
        let streamed = w.finish(&end).unwrap();
        assert_eq!(timeless(&kept), timeless(&streamed));
        for f in ["ticks.csv", "targets.csv", "events.csv"] {
            let a = fs::read(dir.path().join("kept").join(f)).unwrap();
            let b = fs::read(dir.path().join("streamed").join(f)).unwrap();
            assert_eq!(a, b, "{f}");
        }
        for f in crate::report::output::FILES {
            assert!(dir.path().join("streamed").join(f).is_file(), "{f}");
        }
    }

    #[test]
    fn a_stop_request_ends_the_run_at_a_tick_boundary() {
        let (s, opts) = fig3(50);
        let dir = tempfile::tempdir().unwrap();
        let stop = std::sync::atomic::AtomicBool::new(false);
        let mut w = RunWriter::new(dir.path(), &s, WriterOptions::default());
        let mut link = InProcLink::<f64>::new();
        let (end, failed) = run_observed(
            &s,
            &mut link,
            &opts,
            &mut |done| {
                if done == 17 {
                    stop.store(true, std::sync::atomic::Ordering::SeqCst);
                }
            },
            &mut w,
            Some(&stop),
        )
        .unwrap();
        assert!(failed.is_none() && end.interrupted);
        assert_eq!(end.ticks_run, 17);
        let summary = w.finish(&end).unwrap();
        assert!(summary.interrupted);
        assert_eq!(summary.ticks, 17);
        let rows = fs::read_to_string(dir.path().join("ticks.csv")).unwrap();
        assert_eq!(rows.lines().count(), 1 + 17 * s.robots.len());
    }

    #[test]
    fn snapshots_stay_under_their_cap_and_keep_the_last_tick() {
        let (s, opts) = fig3(3);
        let log = run(&s, &mut InProcLink::<f64>::new(), &opts, &mut |_| {}).unwrap();
        let mut snaps = Snapshots::new();
        let n = 5 * u32::try_from(Snapshots::CAP).unwrap() + 3;
        for k in 0..n {
            let mut t = log.ticks[0].clone();
            t.tick = k;
            snaps.push(&t);
        }
        let kept = snaps.ticks();
        assert!(kept.len() <= Snapshots::CAP + 1, "{}", kept.len());
        assert_eq!(snaps.every(), 8);
        assert!(kept[..kept.len() - 1]
            .iter()
            .all(|t| t.tick % snaps.every() == 0));
        assert_eq!(kept.last().unwrap().tick, n - 1);
        assert!(kept.windows(2).all(|w| w[0].tick < w[1].tick));
    }
}
