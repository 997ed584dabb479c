//! `run.mcap`: the run for Foxglove (and any MCAP reader), written tick by tick.
//!
//! Every message is JSON (`message_encoding` `json`) with a JSON schema (`jsonschema`); the
//! scenes and the log use Foxglove's well-known schemas (`foxglove.SceneUpdate`,
//! `foxglove.Log`, their JSON schemas vendored from the Foxglove SDK in
//! `assets/foxglove/`, MIT), so that Foxglove's 3D, Plot and Log panels show them as they are.
//! The channels ([`CHANNELS`]):
//!
//! | topic | schema | per tick | what |
//! |---|---|---|---|
//! | `/vigil/scene` | `foxglove.SceneUpdate` | yes | robots (sphere, velocity arrow, label; red when jammed or in a sensing disc), true targets (black), estimates (sphere and 1σ/2σ covariance ellipses) |
//! | `/vigil/zones` | `foxglove.SceneUpdate` | yes | per zone: μ with its 1σ and 2σ ellipses, the planner's belief (its 2σ ellipse and mean, `zones.csv`), the true disc, the planner's keep-out boundary (eq. 11; a jammer's eq. 13 per robot at that tick's c*, with the true disc δ₂·c*) |
//! | `/vigil/tick` | `vigil.Tick` | yes | plot-able numbers: traces, commands, status, exact risk, tick cost, round trip |
//! | `/vigil/events` | `foxglove.Log` | no | `events.csv`'s events |
//!
//! Timestamps are simulated time, tick × dt, in ns (log and publish time alike). The frame is
//! `world` (x, y in m; z = 0), so the 3D panel needs no transform. The file is written in
//! zstd-compressed chunks of at most [`CHUNK_BYTES`] and a chunk is closed at least every
//! [`FLUSH_EVERY`] of wall time: a run that dies leaves every closed chunk readable; one that
//! ends (Ctrl-C included) has the summary and footer too.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::{Cholesky, Matrix2, Vector2};
use planner::risk::RiskZone;
use serde::Serialize;
use serde_json::{json, Value};

use crate::report::live::LiveServer;
use crate::report::plot::keep_out_points;
use crate::scenario::Scenario;
use crate::session::{Answer, Event, EventKind, RunStart, TickRecord};

/// One channel of `run.mcap`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Its topic.
    pub topic: &'static str,
    /// Its schema's name.
    pub schema: &'static str,
    /// One message per tick (else: one per event).
    pub per_tick: bool,
}

/// The schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// The channels, in the order they are declared (module docs).
pub const CHANNELS: [ChannelSpec; 4] = [
    ChannelSpec {
        topic: "/vigil/scene",
        schema: "foxglove.SceneUpdate",
        per_tick: true,
    },
    ChannelSpec {
        topic: "/vigil/zones",
        schema: "foxglove.SceneUpdate",
        per_tick: true,
    },
    ChannelSpec {
        topic: "/vigil/tick",
        schema: "vigil.Tick",
        per_tick: true,
    },
    ChannelSpec {
        topic: "/vigil/events",
        schema: "foxglove.Log",
        per_tick: false,
    },
];

/// Each channel's schema (in [`CHANNELS`] order): Foxglove's vendored JSON schemas for the
/// scenes and the log, `tick_schema` for `/vigil/tick`. `run.mcap` and `--live` alike.
pub fn channel_schemas() -> [String; 4] {
    CHANNELS.map(|c| match c.schema {
        "foxglove.SceneUpdate" => SCENE_UPDATE_SCHEMA.to_string(),
        "foxglove.Log" => LOG_SCHEMA.to_string(),
        _ => tick_schema().to_string(),
    })
}

/// The uncompressed size at which a chunk is closed (bytes).
pub const CHUNK_BYTES: u64 = 1024 * 1024;
/// A chunk is closed at least this often (wall time), so a crash loses at most this much.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

static SCENE_UPDATE_SCHEMA: &str = include_str!("../../assets/foxglove/SceneUpdate.json");
static LOG_SCHEMA: &str = include_str!("../../assets/foxglove/Log.json");

/// The JSON schema of `/vigil/tick`.
fn tick_schema() -> Value {
    let num = json!({"type": "number"});
    let nums = |what: &str| json!({"type": "array", "items": {"type": ["number", "null"]}, "description": what});
    json!({
        "title": "vigil.Tick",
        "description": "One tick of a vigil run: the planner's answer and the figures to plot",
        "type": "object",
        "properties": {
            "timestamp": {"type": "object", "title": "time",
                "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "tick": {"type": "integer"},
            "t": {"type": "number", "description": "simulated time (s)"},
            "status": {"type": "string", "description": "solved, iteration_limit, infeasible, stalled, numerical_fault, nack, no_reply"},
            "status_code": {"type": "integer", "description": "the planned statuses in wire order (0 solved, 1 iteration_limit, 2 infeasible, 3 stalled, 4 numerical_fault, 5 budget_exhausted, …), then nack, then no_reply"},
            "iterations": {"type": "integer"},
            "cost": {"type": "integer", "description": "the planner's tick cost from telemetry (µs on the host, cycles on an MCU)"},
            "round_trip_us": {"type": "integer"},
            "trace": nums("per target: the planner's covariance trace (m²), null without an answer"),
            "trace_sum": {"type": ["number", "null"], "description": "the sum of the traces (m²), null without an answer"},
            "error_m": nums("per target: ‖estimate − truth‖ (m)"),
            "max_p_sensing": nums("per sensing zone: the largest exact risk over the robots"),
            "max_p_jam": nums("per jammer: the largest exact risk over the robots"),
            "robots": {"type": "array", "items": {"type": "object", "properties": {
                "x": num, "y": num, "ux": num, "uy": num, "speed": num,
                "sensor_ok": {"type": "boolean"}, "jammed": {"type": "boolean"},
                "attacked": {"type": "boolean"}, "c_star": num,
                "p_sensing": nums("per sensing zone: the exact risk of the planned move"),
                "p_jam": nums("per jammer: the exact risk of the planned move")
            }}}
        }
    })
}

/// Code of an answer in `/vigil/tick` (`status_code`): the planned statuses in wire order
/// ([`Answer::PLANNED`]: 0 solved, 1 iteration_limit, …), then nack, then no_reply.
fn status_code(a: &Answer) -> usize {
    let planned = Answer::PLANNED.len();
    Answer::PLANNED
        .iter()
        .position(|p| p == a)
        .unwrap_or(if matches!(a, Answer::Refused(_)) {
            planned
        } else {
            planned + 1
        })
}

/// Rounded to 1 mm (and the orientations to 1e-3): the file stays small, the 3D panel
/// cannot tell.
fn r4(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// `time` and `duration` of the Foxglove schemas.
#[derive(Debug, Clone, Copy, Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

fn time(ns: u64) -> Time {
    Time {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

/// `foxglove.Color`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Rgba {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

fn colour(rgb: (u8, u8, u8), a: f64) -> Rgba {
    Rgba {
        r: r4(f64::from(rgb.0) / 255.0),
        g: r4(f64::from(rgb.1) / 255.0),
        b: r4(f64::from(rgb.2) / 255.0),
        a,
    }
}

/// `foxglove.Vector3` and `foxglove.Point3`.
#[derive(Debug, Clone, Copy, Serialize)]
struct V3 {
    x: f64,
    y: f64,
    z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Pose {
    position: V3,
    orientation: Quat,
}

fn pose(x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        position: V3 {
            x: r4(x),
            y: r4(y),
            z: 0.0,
        },
        orientation: Quat {
            x: 0.0,
            y: 0.0,
            z: r4((yaw / 2.0).sin()),
            w: r4((yaw / 2.0).cos()),
        },
    }
}

/// `foxglove.SpherePrimitive`.
#[derive(Debug, Serialize)]
struct Sphere {
    pose: Pose,
    size: V3,
    color: Rgba,
}

fn sphere(x: f64, y: f64, d: f64, color: Rgba) -> Sphere {
    Sphere {
        pose: pose(x, y, 0.0),
        size: V3 { x: d, y: d, z: d },
        color,
    }
}

/// `foxglove.ArrowPrimitive`.
#[derive(Debug, Serialize)]
struct Arrow {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Rgba,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Serialize)]
struct Text {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Rgba,
    text: String,
}

fn text(x: f64, y: f64, text: String, color: Rgba) -> Text {
    Text {
        pose: pose(x, y, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color,
        text,
    }
}

/// `foxglove.LinePrimitive` (a LINE_STRIP, type 0).
#[derive(Debug, Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Rgba,
    colors: [Rgba; 0],
    indices: [u32; 0],
}

fn line(points: &[(f64, f64)], thickness: f64, color: Rgba) -> Line {
    Line {
        kind: 0,
        pose: pose(0.0, 0.0, 0.0),
        thickness,
        scale_invariant: true,
        points: points
            .iter()
            .map(|&(x, y)| V3 {
                x: r4(x),
                y: r4(y),
                z: 0.0,
            })
            .collect(),
        color,
        colors: [],
        indices: [],
    }
}

/// `foxglove.SceneEntity` (in frame `world`, lifetime 0: until replaced by the next tick's).
#[derive(Debug, Serialize)]
struct Entity {
    timestamp: Time,
    frame_id: &'static str,
    id: String,
    lifetime: Time,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: Vec<Arrow>,
    cubes: [u8; 0],
    spheres: Vec<Sphere>,
    cylinders: [u8; 0],
    lines: Vec<Line>,
    triangles: [u8; 0],
    texts: Vec<Text>,
    models: [u8; 0],
}

fn entity(id: String, ns: u64) -> Entity {
    Entity {
        timestamp: time(ns),
        frame_id: "world",
        id,
        lifetime: time(0),
        frame_locked: false,
        metadata: [],
        arrows: Vec::new(),
        cubes: [],
        spheres: Vec::new(),
        cylinders: [],
        lines: Vec::new(),
        triangles: [],
        texts: Vec::new(),
        models: [],
    }
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Serialize)]
struct SceneUpdate {
    deletions: [u8; 0],
    entities: Vec<Entity>,
}

/// `foxglove.Log`.
#[derive(Debug, Serialize)]
struct Log {
    timestamp: Time,
    level: u8,
    message: String,
    name: &'static str,
    file: &'static str,
    line: u32,
}

/// One robot in `vigil.Tick`.
#[derive(Debug, Serialize)]
struct RobotNumbers<'a> {
    x: f64,
    y: f64,
    ux: f64,
    uy: f64,
    speed: f64,
    sensor_ok: bool,
    jammed: bool,
    attacked: bool,
    c_star: f64,
    p_sensing: &'a [f64],
    p_jam: &'a [f64],
}

/// `vigil.Tick` ([`tick_schema`]).
#[derive(Debug, Serialize)]
struct TickNumbers<'a> {
    timestamp: Time,
    tick: u32,
    t: f64,
    status: &'static str,
    status_code: usize,
    iterations: u16,
    cost: u32,
    round_trip_us: u64,
    trace: Vec<f64>,
    trace_sum: f64,
    error_m: Vec<f64>,
    max_p_sensing: Vec<f64>,
    max_p_jam: Vec<f64>,
    robots: Vec<RobotNumbers<'a>>,
}

/// Points on a curve of 24 segments.
const SEGMENTS: usize = 24;

#[allow(clippy::cast_precision_loss, reason = "a handful of segment indices")]
fn unit(k: usize) -> Vector2<f64> {
    let a = k as f64 / SEGMENTS as f64 * std::f64::consts::TAU;
    Vector2::new(a.cos(), a.sin())
}

fn ellipse(mean: Vector2<f64>, cov: &Matrix2<f64>, k: f64) -> Vec<(f64, f64)> {
    let l = Cholesky::new(*cov).map_or_else(Matrix2::zeros, |c| c.l());
    (0..=SEGMENTS)
        .map(|s| {
            let p = mean + l * unit(s) * k;
            (p.x, p.y)
        })
        .collect()
}

fn circle(c: Vector2<f64>, r: f64) -> Vec<(f64, f64)> {
    (0..=SEGMENTS)
        .map(|s| {
            let p = c + unit(s) * r;
            (p.x, p.y)
        })
        .collect()
}

/// A colour-blind-safe qualitative palette (Okabe and Ito) for the robots; targets are black,
/// estimates take their target's index in it, shifted.
const PALETTE: [(u8, u8, u8); 7] = [
    (0, 114, 178),
    (230, 159, 0),
    (0, 158, 115),
    (204, 121, 167),
    (86, 180, 233),
    (213, 94, 0),
    (240, 228, 66),
];
const SENSING: (u8, u8, u8) = (214, 51, 132);
const COMM: (u8, u8, u8) = (31, 96, 196);
const ALERT: (u8, u8, u8) = (220, 20, 20);

/// A zone as drawn: μ, Σ, the true centre, and the radius (sensing) or δ₂ (jammer).
type ZoneTruth = (Vector2<f64>, Matrix2<f64>, Vector2<f64>, f64);

/// What the zones' drawing needs, fixed for the run.
struct Zones {
    sensing: Vec<ZoneTruth>,
    comm: Vec<ZoneTruth>,
    /// The planner's variant's zones (for the keep-out boundaries); none without a config.
    sensing_keep_out: Vec<(RiskZone<f64>, f64)>,
    comm_keep_out: Vec<(RiskZone<f64>, f64)>,
}

/// `run.mcap` being written.
pub struct McapOut<W: Write + Seek> {
    w: ::mcap::Writer<W>,
    /// Channel ids in [`CHANNELS`] order.
    ids: [u16; 4],
    seq: u32,
    dt_ns: u64,
    zones: Zones,
    last_close: Instant,
    /// The message being written (reused).
    buf: Vec<u8>,
    /// Where the messages also go, live.
    live: Option<Arc<LiveServer>>,
}

fn mcap_err(e: ::mcap::McapError) -> String {
    format!("run.mcap: {e}")
}

fn mat(c: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(c[0][0], c[0][1], c[1][0], c[1][1])
}

impl<W: Write + Seek> McapOut<W> {
    /// Starts `run.mcap` on `w`: the header, the schemas and channels, and `metadata` (the
    /// run's identity) as a metadata record named `vigil`.
    pub fn new(
        w: W,
        s: &Scenario,
        start: &RunStart<'_>,
        metadata: &BTreeMap<String, String>,
    ) -> Result<McapOut<W>, String> {
        Self::with_live(w, s, start, metadata, None)
    }

    /// [`McapOut::new`], and every message also handed to `live` (`--live`).
    pub fn with_live(
        w: W,
        s: &Scenario,
        start: &RunStart<'_>,
        metadata: &BTreeMap<String, String>,
        live: Option<Arc<LiveServer>>,
    ) -> Result<McapOut<W>, String> {
        let mut w = ::mcap::WriteOptions::new()
            .profile("")
            .library(concat!("vigil hil-sim ", env!("CARGO_PKG_VERSION")))
            .compression(Some(::mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            .create(w)
            .map_err(mcap_err)?;
        let mut ids = [0u16; 4];
        for ((id, c), data) in ids.iter_mut().zip(CHANNELS).zip(channel_schemas()) {
            let schema = w
                .add_schema(c.schema, SCHEMA_ENCODING, data.as_bytes())
                .map_err(mcap_err)?;
            *id = w
                .add_channel(schema, c.topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        w.write_metadata(&::mcap::records::Metadata {
            name: "vigil".into(),
            metadata: metadata.clone(),
        })
        .map_err(mcap_err)?;
        let world = start.world;
        let mut cfg = s.config().ok();
        if let Some(c) = cfg.as_mut() {
            start.planner.planner_config(c);
        }
        let zones = Zones {
            sensing: s
                .mission
                .sensing_zones
                .iter()
                .zip(&world.sensing_zones)
                .map(|(z, t)| (Vector2::from(z.mean), mat(&z.cov), t.centre, t.radius))
                .collect(),
            comm: s
                .mission
                .comm_zones
                .iter()
                .zip(&world.comm_zones)
                .map(|(z, t)| (Vector2::from(z.mean), mat(&z.cov), t.centre, t.delta))
                .collect(),
            sensing_keep_out: cfg.as_ref().map_or_else(Vec::new, |c| {
                c.sensing_zones
                    .iter()
                    .map(|z| (RiskZone::sensing(z), z.radius))
                    .collect()
            }),
            comm_keep_out: cfg.as_ref().map_or_else(Vec::new, |c| {
                c.comm_zones
                    .iter()
                    .map(|z| (RiskZone::comm(z), z.delta))
                    .collect()
            }),
        };
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a validated dt > 0 of whole ms, in ns"
        )]
        let dt_ns = (start.dt * 1e9).round() as u64;
        Ok(McapOut {
            w,
            ids,
            seq: 0,
            dt_ns,
            zones,
            last_close: Instant::now(),
            buf: Vec::with_capacity(1 << 14),
            live,
        })
    }

    fn write<T: Serialize>(&mut self, channel: usize, ns: u64, msg: &T) -> Result<(), String> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| format!("run.mcap: {e}"))?;
        self.seq = self.seq.wrapping_add(1);
        if let Some(live) = &self.live {
            live.publish(channel, ns, &self.buf);
        }
        self.w
            .write_to_known_channel(
                &::mcap::records::MessageHeader {
                    channel_id: self.ids[channel],
                    sequence: self.seq,
                    log_time: ns,
                    publish_time: ns,
                },
                &self.buf,
            )
            .map_err(mcap_err)
    }

    /// Writes a tick's messages, and its events.
    pub fn tick(&mut self, t: &TickRecord, events: &[Event]) -> Result<(), String> {
        let ns = u64::from(t.tick) * self.dt_ns;
        let scene = self.scene(t, ns);
        self.write(0, ns, &scene)?;
        let zones = self.zones_scene(t, ns);
        self.write(1, ns, &zones)?;
        self.write(2, ns, &numbers(t, ns))?;
        for e in events {
            let level = match e.kind {
                EventKind::SensorRecovered | EventKind::FailsafeResumed => 2,
                _ => 3,
            };
            let message = if e.detail.is_empty() {
                format!("robot {}: {}", e.robot, e.kind.as_str())
            } else {
                format!("robot {}: {} ({})", e.robot, e.kind.as_str(), e.detail)
            };
            let log = Log {
                timestamp: time(ns),
                level,
                message,
                name: "vigil",
                file: "",
                line: 0,
            };
            self.write(3, ns, &log)?;
        }
        if self.last_close.elapsed() >= FLUSH_EVERY {
            self.w.flush().map_err(mcap_err)?;
            self.last_close = Instant::now();
        }
        Ok(())
    }

    fn scene(&self, t: &TickRecord, ns: u64) -> SceneUpdate {
        let mut entities = Vec::with_capacity(t.robots.len() + 2 * t.targets.len());
        for (i, r) in t.robots.iter().enumerate() {
            let alert = r.jammed || r.attacked;
            let c = colour(
                if alert {
                    ALERT
                } else {
                    PALETTE[i % PALETTE.len()]
                },
                1.0,
            );
            let (x, y) = (r.position.x, r.position.y);
            let speed = r.applied[0].hypot(r.applied[1]);
            let mut e = entity(format!("robot/{i}"), ns);
            if speed > 1e-3 {
                // Its length: one second of travel at the applied velocity.
                e.arrows.push(Arrow {
                    pose: pose(x, y, r.applied[1].atan2(r.applied[0])),
                    shaft_length: r4(0.7 * speed),
                    shaft_diameter: 0.04,
                    head_length: r4(0.3 * speed),
                    head_diameter: 0.1,
                    color: c,
                });
            }
            let mut label = format!("R{i}");
            if r.jammed {
                label += " jammed";
            }
            if !r.sensor_ok {
                label += " sensor down";
            }
            e.spheres.push(sphere(x, y, 0.3, c));
            e.texts.push(text(x + 0.25, y + 0.25, label, c));
            entities.push(e);
        }
        for (j, g) in t.targets.iter().enumerate() {
            let black = colour((0, 0, 0), 1.0);
            let mut e = entity(format!("target/{j}"), ns);
            e.spheres.push(sphere(g.truth.x, g.truth.y, 0.25, black));
            e.texts.push(text(
                g.truth.x + 0.2,
                g.truth.y - 0.3,
                format!("T{j}"),
                black,
            ));
            entities.push(e);
            let c = PALETTE[(j + 3) % PALETTE.len()];
            let cov = mat(&g.covariance);
            let mut e = entity(format!("estimate/{j}"), ns);
            e.spheres
                .push(sphere(g.estimate.x, g.estimate.y, 0.12, colour(c, 0.9)));
            e.lines
                .push(line(&ellipse(g.estimate, &cov, 1.0), 2.0, colour(c, 1.0)));
            e.lines
                .push(line(&ellipse(g.estimate, &cov, 2.0), 1.0, colour(c, 0.7)));
            entities.push(e);
        }
        SceneUpdate {
            deletions: [],
            entities,
        }
    }

    fn zones_scene(&self, t: &TickRecord, ns: u64) -> SceneUpdate {
        let mut entities = Vec::new();
        let z = &self.zones;
        for (l, &(mean, ref cov, centre, radius)) in z.sensing.iter().enumerate() {
            let mut e = entity(format!("sensing/{l}"), ns);
            e.spheres
                .push(sphere(mean.x, mean.y, 0.1, colour(SENSING, 1.0)));
            e.lines
                .push(line(&ellipse(mean, cov, 1.0), 2.0, colour(SENSING, 0.9)));
            e.lines
                .push(line(&ellipse(mean, cov, 2.0), 1.0, colour(SENSING, 0.6)));
            e.lines
                .push(line(&circle(centre, radius), 2.0, colour(SENSING, 0.5)));
            belief_lines(&mut e, t, false, l, SENSING);
            if let Some((rz, b)) = z.sensing_keep_out.get(l) {
                e.lines.push(line(
                    &keep_out_points(rz, *b, SEGMENTS),
                    3.0,
                    colour(SENSING, 1.0),
                ));
            }
            entities.push(e);
        }
        for (k, &(mean, ref cov, centre, delta)) in z.comm.iter().enumerate() {
            let mut e = entity(format!("jammer/{k}"), ns);
            e.spheres
                .push(sphere(mean.x, mean.y, 0.1, colour(COMM, 1.0)));
            e.spheres
                .push(sphere(centre.x, centre.y, 0.2, colour(COMM, 0.8)));
            e.lines
                .push(line(&ellipse(mean, cov, 1.0), 2.0, colour(COMM, 0.9)));
            e.lines
                .push(line(&ellipse(mean, cov, 2.0), 1.0, colour(COMM, 0.6)));
            belief_lines(&mut e, t, true, k, COMM);
            for r in t.robots.iter().filter(|r| r.c_star > 0.0) {
                e.lines.push(line(
                    &circle(centre, delta * r.c_star),
                    1.0,
                    colour(COMM, 0.4),
                ));
                if let Some((rz, d)) = z.comm_keep_out.get(k) {
                    e.lines.push(line(
                        &keep_out_points(rz, d * r.c_star, SEGMENTS),
                        2.0,
                        colour(COMM, 1.0),
                    ));
                }
            }
            entities.push(e);
        }
        SceneUpdate {
            deletions: [],
            entities,
        }
    }

    /// Closes the file: the last chunk, the summary and the footer. Returns the writer.
    pub fn finish(mut self) -> Result<W, String> {
        self.w.finish().map_err(mcap_err)?;
        Ok(self.w.into_inner())
    }
}

/// The zone's belief at this tick (`TickRecord::zones`; the prior until an attack moves it):
/// its 2σ ellipse and its mean.
fn belief_lines(e: &mut Entity, t: &TickRecord, comm: bool, index: usize, c: (u8, u8, u8)) {
    let Some(z) = t.zones.iter().find(|z| z.comm == comm && z.index == index) else {
        return;
    };
    let cov = Matrix2::new(
        z.covariance[0][0],
        z.covariance[0][1],
        z.covariance[1][0],
        z.covariance[1][1],
    );
    e.lines
        .push(line(&ellipse(z.mean, &cov, 2.0), 1.5, colour(c, 1.0)));
    e.spheres
        .push(sphere(z.mean.x, z.mean.y, 0.06, colour(c, 0.6)));
}

/// The `/vigil/tick` message of a tick.
fn numbers(t: &TickRecord, ns: u64) -> TickNumbers<'_> {
    let trace: Vec<f64> = t.targets.iter().map(|g| g.trace).collect();
    let finite: Vec<f64> = trace.iter().copied().filter(|v| v.is_finite()).collect();
    let n_sensing = t.risk.first().map_or(0, |r| r.sensing.len());
    let n_comm = t.risk.first().map_or(0, |r| r.comm.len());
    let max_over = |f: &dyn Fn(&crate::risk::exact::RobotRisk) -> Option<f64>| {
        t.risk.iter().filter_map(f).fold(0.0, f64::max)
    };
    TickNumbers {
        timestamp: time(ns),
        tick: t.tick,
        t: t.time,
        status: t.answer.as_str(),
        status_code: status_code(&t.answer),
        iterations: t.iterations,
        cost: t.cost,
        round_trip_us: t.round_trip_us,
        trace_sum: if finite.is_empty() {
            f64::NAN
        } else {
            finite.iter().sum()
        },
        trace,
        error_m: t
            .targets
            .iter()
            .map(|g| (g.estimate - g.truth).norm())
            .collect(),
        max_p_sensing: (0..n_sensing)
            .map(|l| max_over(&|r| r.sensing.get(l).copied()))
            .collect(),
        max_p_jam: (0..n_comm)
            .map(|k| max_over(&|r| r.comm.get(k).copied()))
            .collect(),
        robots: t
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let risk = t.risk.get(i);
                RobotNumbers {
                    x: r4(r.position.x),
                    y: r4(r.position.y),
                    ux: r.applied[0],
                    uy: r.applied[1],
                    speed: r.applied[0].hypot(r.applied[1]),
                    sensor_ok: r.sensor_ok,
                    jammed: r.jammed,
                    attacked: r.attacked,
                    c_star: r.c_star,
                    p_sensing: risk.map_or(&[], |r| r.sensing.as_slice()),
                    p_jam: risk.map_or(&[], |r| r.comm.as_slice()),
                }
            })
            .collect(),
    }
}
