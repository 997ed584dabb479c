//! Closed-loop tick sequences for the benchmarks and the work-bound test: targets circle
//! counter-clockwise, robots apply the planner's commands exactly, sensors measure with the
//! planner's noise model. Shared by `benches/tick.rs` and `tests/work_bounds.rs`.
#![allow(dead_code)]
#![allow(
    clippy::cast_possible_truncation,
    reason = "test data: indices below the capacities; the wire form rounds f64 to f32 on purpose"
)]

use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use planner::measurement::{information, predict, GEOMETRY_EPS};
use planner::model::{CommZone, Config, RobotLimits, SensingZone, TargetPrior};
use planner::tick::{MeasurementInput, Planner, RobotInput, TickInput};
use planner::Real;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A benchmark size: robots, targets, sensing zones, communication zones.
#[derive(Clone, Copy, Debug)]
pub struct Size(pub usize, pub usize, pub usize, pub usize);

/// The benchmarked sizes, from the smallest to full capacity (16 robots, 8 targets).
pub const SIZES: [Size; 4] = [
    Size(2, 2, 1, 0),
    Size(4, 2, 1, 1),
    Size(8, 4, 2, 2),
    Size(16, 8, 4, 4),
];

impl core::fmt::Display for Size {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}r-{}t-{}s-{}c", self.0, self.1, self.2, self.3)
    }
}

/// A target's circle: centre (m), radius (m), angular speed (rad/s).
pub type Circle = (Vector2<f64>, f64, f64);

/// The mission for a size: targets on circles around the origin, zones on a ring between
/// them, robots starting on a smaller ring.
pub fn mission(size: Size, seed: u64) -> (Config<f64>, Vec<Vector2<f64>>, Vec<Circle>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Size(m, n, s, c) = size;
    let mut cfg = Config::<f64>::new(m, 0.1, 1.0);
    cfg.w_control = 2e-3;
    cfg.comm_range = 6.0;
    cfg.min_separation = 0.3;
    cfg.process_noise = 0.01;
    let mut circles = Vec::new();
    for j in 0..n {
        let a = std::f64::consts::TAU * j as f64 / n as f64;
        let centre = Vector2::new(4.0 * a.cos(), 4.0 * a.sin());
        circles.push((centre, 1.5, 0.4));
        cfg.targets
            .push(TargetPrior {
                mean: Vector4::new(centre.x + 1.5, centre.y, 0.0, 0.6),
                cov: Matrix4::identity() * 0.5,
            })
            .unwrap();
    }
    for l in 0..s {
        let a = std::f64::consts::TAU * (l as f64 + 0.5) / s as f64;
        cfg.sensing_zones
            .push(SensingZone {
                mean: Vector2::new(6.5 * a.cos(), 6.5 * a.sin()),
                cov: Matrix2::identity() * rng.random_range(0.05..0.2),
                radius: 0.8,
                eps: 0.1,
            })
            .unwrap();
    }
    for k in 0..c {
        let a = std::f64::consts::TAU * (k as f64 + 0.25) / c as f64;
        cfg.comm_zones
            .push(CommZone {
                mean: Vector2::new(8.0 * a.cos(), 8.0 * a.sin()),
                cov: Matrix2::identity() * rng.random_range(0.05..0.2),
                delta: 0.5,
                eps: 0.9,
            })
            .unwrap();
    }
    let robots = (0..m)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / m as f64;
            Vector2::new(2.0 * a.cos(), 2.0 * a.sin())
        })
        .collect();
    (cfg, robots, circles)
}

/// Runs the closed loop for `ticks` ticks with an f64 planner and returns the inputs it saw:
/// the mission under the paper's limits (a per-axis box of 1 m/s), every robot reporting
/// zero velocity.
pub fn record(size: Size, seed: u64, ticks: usize) -> (Config<f64>, Vec<TickInput<f64>>) {
    record_with(size, seed, ticks, None)
}

/// [`record`] with the mission's robots under `limits` instead of the paper's (the flyable
/// default: `RobotLimits::flyable()`); under any limits but the paper's each robot reports
/// its last command as its velocity, as a robot that flies it does (the acceleration bound
/// and the braking-aware standoff are centred on it).
pub fn record_with(
    size: Size,
    seed: u64,
    ticks: usize,
    limits: Option<RobotLimits<f64>>,
) -> (Config<f64>, Vec<TickInput<f64>>) {
    let (mut cfg, mut robots, circles) = mission(size, seed);
    if let Some(l) = limits {
        cfg.limits = l;
    }
    let report_velocity = !cfg.limits.is_paper();
    let mut velocities = vec![Vector2::zeros(); robots.len()];
    let mut planner = Planner::new(cfg.clone()).expect("valid mission");
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut inputs = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let t = k as f64 * cfg.dt;
        let truth: Vec<Vector2<f64>> = circles
            .iter()
            .map(|(c, r, w)| c + Vector2::new((w * t).cos(), (w * t).sin()) * *r)
            .collect();
        let mut input = TickInput {
            seq: k as u32 + 1,
            time: t,
            robots: Default::default(),
            measurements: Default::default(),
        };
        for (i, r) in robots.iter().enumerate() {
            input
                .robots
                .push(RobotInput {
                    position: *r,
                    velocity: velocities[i],
                    sensor_ok: true,
                    link_ok: true,
                })
                .unwrap();
            for (j, tr) in truth.iter().enumerate() {
                let z = predict(r, tr);
                let d = ((r - tr).norm_squared() + GEOMETRY_EPS).sqrt();
                let (a, b) = information(&cfg.sensor, d);
                let range = z.x + Normal::new(0.0, (1.0 / a).sqrt()).unwrap().sample(&mut rng);
                let bearing = z.y + Normal::new(0.0, (1.0 / b).sqrt()).unwrap().sample(&mut rng);
                input
                    .measurements
                    .push(MeasurementInput {
                        robot: i as u8,
                        target: j as u8,
                        range: range.max(0.0),
                        bearing,
                    })
                    .unwrap();
            }
        }
        let out = planner.tick(&input).expect("tick");
        for ((r, v), u) in robots
            .iter_mut()
            .zip(velocities.iter_mut())
            .zip(out.commands.iter())
        {
            let u = Vector2::new(u[0], u[1]);
            *r += u * cfg.dt;
            if report_velocity {
                *v = u;
            }
        }
        inputs.push(input);
    }
    (cfg, inputs)
}

/// The recorded inputs in another scalar type.
pub fn cast_inputs<G: Real>(inputs: &[TickInput<f64>]) -> Vec<TickInput<G>> {
    inputs
        .iter()
        .map(|i| TickInput {
            seq: i.seq,
            time: G::lit(i.time),
            robots: i
                .robots
                .iter()
                .map(|r| RobotInput {
                    position: r.position.map(G::lit),
                    velocity: r.velocity.map(G::lit),
                    sensor_ok: r.sensor_ok,
                    link_ok: r.link_ok,
                })
                .collect(),
            measurements: i
                .measurements
                .iter()
                .map(|m| MeasurementInput {
                    robot: m.robot,
                    target: m.target,
                    range: G::lit(m.range),
                    bearing: G::lit(m.bearing),
                })
                .collect(),
        })
        .collect()
}

/// The wire TickInput at tick `k` of a closed loop: the robots at `robots`, every robot
/// measuring every target on its circle noise-free, quantised as on the wire. Shared by the
/// soak test and the firmware's QEMU session test.
pub fn wire_input(
    k: u32,
    dt: f64,
    robots: &[Vector2<f64>],
    circles: &[Circle],
) -> protocol::TickInput {
    use protocol::units::{cm_from_m, range_cm_from_m};
    let t = f64::from(k) * dt;
    let mut input = protocol::TickInput {
        time_ms: 100 * k,
        robots: Default::default(),
        measurements: Default::default(),
    };
    for (i, r) in robots.iter().enumerate() {
        input
            .robots
            .push(protocol::RobotInput {
                pos_cm: [cm_from_m(r.x as f32), cm_from_m(r.y as f32)],
                vel_mm_s: [0, 0],
                sensor_ok: true,
                link_ok: true,
            })
            .unwrap();
        for (j, (c, radius, w)) in circles.iter().enumerate() {
            let truth = c + Vector2::new((w * t).cos(), (w * t).sin()) * *radius;
            let z = predict(r, &truth);
            input
                .measurements
                .push(protocol::Measurement {
                    robot: i as u8,
                    target: j as u8,
                    range_cm: range_cm_from_m(z.x as f32),
                    bearing: protocol::Bearing::from_rad(z.y as f32),
                })
                .unwrap();
        }
    }
    input
}
