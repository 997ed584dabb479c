//! The planner's model on the wire: parse a [`protocol`] message into the planner's types, and
//! emit the planner's types as messages (smoltcp's `parse` / `emit` pair).
//!
//! This module is the only mapping between [`protocol::Config`] and [`Config`], and between
//! [`protocol::TickInput`] and [`TickInput`]; the firmware, the host's planner process, the
//! simulator and the tests all go through it.
//!
//! - [`parse_config`] converts every f32 into the planner's scalar type (exact: f32 widens to
//!   f64 without rounding) and validates the result ([`Config::validate`]): a Config that does
//!   not fit or does not make sense is a [`ConfigError`] naming the field, never a truncation.
//! - [`emit_config`] rounds to f32 (to nearest). For an f32 Config, `parse_config(emit_config(c))`
//!   is `c` exactly; for an f64 one, `c` rounded to f32.
//! - A tick's input is parsed entry by entry ([`parse_robot`], [`parse_measurement`]); the
//!   planner's entry checks (finite, known indices, working sensor) are the tick's own
//!   ([`crate::tick`]), since they decide what a tick counts as rejected.
//!
//! Units on the wire are SI in f32 for the Config; positions in cm, ranges in cm and bearings
//! as [`protocol::Bearing`] in the TickInput (`protocol/SPEC.md`).

use heapless::Vec;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use protocol::units::{m_from_cm, m_from_range_cm, mps_from_mm_s};

use crate::capacity::MAX_ROBOTS;
use crate::model::{
    check_count, BeliefMode, CommZone, Config, ConfigError, ControlCost, Failsafe, FailsafeMode,
    Field, Jammed, MotionModel, Parked, Reason, RobotLimits, SensingZone, SensorModel,
    SolverSettings, SpeedLimit, Standoff, TargetPrior, Workspace,
};
use crate::tick::{MeasurementInput, Planner, RobotInput, TickError, TickInput, TickOutput};
use crate::{Kernel, Real};

/// The wire Config as the planner's, validated.
///
/// Never inlined: on the MCU its temporaries then do not widen the Config path's frame.
#[inline(never)]
pub fn parse_config<F: Real>(c: &protocol::Config) -> Result<Config<F>, ConfigError> {
    let n = usize::from(c.n_robots);
    check_count(n, MAX_ROBOTS, Field::Robots)?;
    // Built directly in F (no f64 intermediate: on the MCU the Config path's stack is the peak).
    let d = F::from_single;
    let mut cfg = Config::<F>::new(n, d(c.dt_s), F::zero());
    cfg.limits = RobotLimits {
        speed: match c.limits.speed {
            protocol::SpeedLimit::Box { u_max_mps } => SpeedLimit::Box(d(u_max_mps)),
            protocol::SpeedLimit::Norm { v_max_mps } => SpeedLimit::Norm(d(v_max_mps)),
        },
        accel: c.limits.accel_mps2.map(d),
        standoff: c.limits.standoff.map(|s| Standoff {
            distance: d(s.distance_m),
            eps: d(s.eps),
        }),
        failsafe: Failsafe {
            mode: match c.limits.failsafe.mode {
                protocol::FailsafeMode::Hold => FailsafeMode::Hold,
                protocol::FailsafeMode::Retreat => FailsafeMode::Retreat,
            },
            after_ticks: c.limits.failsafe.after_ticks,
        },
    };
    cfg.workspace = c.workspace.map(|w| Workspace {
        min: Vector2::new(d(w[0]), d(w[1])),
        max: Vector2::new(d(w[2]), d(w[3])),
    });
    cfg.w_trace = d(c.w_trace);
    cfg.w_control = d(c.w_control);
    cfg.control = match c.control {
        protocol::ControlCost::Norm { eta } => ControlCost::Norm { eta: d(eta) },
        protocol::ControlCost::Squared => ControlCost::Squared,
    };
    cfg.sensor = SensorModel {
        range_peak: d(c.sensor.range_peak),
        range_shape: d(c.sensor.range_shape),
        bearing_peak: d(c.sensor.bearing_peak),
        bearing_shape: d(c.sensor.bearing_shape),
    };
    cfg.motion = match c.motion {
        protocol::MotionModel::ConstantVelocity => MotionModel::ConstantVelocity,
        protocol::MotionModel::RandomWalk => MotionModel::RandomWalk,
    };
    cfg.process_noise = d(c.process_noise);
    cfg.belief = match c.belief {
        protocol::BeliefMode::Prior => BeliefMode::Prior,
        protocol::BeliefMode::Posterior => BeliefMode::Posterior,
    };
    let over = |field| ConfigError::new(field, Reason::OverCapacity);
    for t in &c.targets {
        let u = t.cov.map(d);
        // Upper triangle row by row: 00 01 02 03 11 12 13 22 23 33.
        let cov = Matrix4::new(
            u[0], u[1], u[2], u[3], u[1], u[4], u[5], u[6], u[2], u[5], u[7], u[8], u[3], u[6],
            u[8], u[9],
        );
        let m = t.mean.map(d);
        cfg.targets
            .push(TargetPrior {
                mean: Vector4::new(m[0], m[1], m[2], m[3]),
                cov,
            })
            .map_err(|_| over(Field::Targets))?;
    }
    let sym2 = |c: &[f32; 3]| Matrix2::new(d(c[0]), d(c[1]), d(c[1]), d(c[2]));
    for z in &c.sensing_zones {
        cfg.sensing_zones
            .push(SensingZone {
                mean: Vector2::new(d(z.mean[0]), d(z.mean[1])),
                cov: sym2(&z.cov),
                radius: d(z.radius_m),
                eps: d(z.eps),
            })
            .map_err(|_| over(Field::SensingZones))?;
    }
    for z in &c.comm_zones {
        cfg.comm_zones
            .push(CommZone {
                mean: Vector2::new(d(z.mean[0]), d(z.mean[1])),
                cov: sym2(&z.cov),
                delta: d(z.delta),
                eps: d(z.eps),
            })
            .map_err(|_| over(Field::CommZones))?;
    }
    cfg.comm_range = d(c.comm_range_m);
    cfg.min_separation = d(c.min_separation_m);
    cfg.solver = SolverSettings {
        tolerance: c.solver.tolerance.map(d),
        max_iterations: c.solver.max_iterations,
    };
    cfg.jammed = match c.jammed {
        protocol::JammedPolicy::Ignore => Jammed::Ignore,
        protocol::JammedPolicy::Rescue => Jammed::Rescue,
    };
    cfg.parked = match c.parked {
        protocol::ParkedPolicy::Stay => Parked::Stay,
        protocol::ParkedPolicy::Pull => Parked::Pull,
    };
    cfg.validate()?;
    Ok(cfg)
}

/// The planner's Config on the wire (f32, rounded to nearest). The Config is validated first,
/// so what is emitted is what [`parse_config`] accepts (up to the f32 rounding of an f64
/// Config: a value valid in f64 can round to an invalid one, which the receiver refuses).
pub fn emit_config<F: Real>(c: &Config<F>) -> Result<protocol::Config, ConfigError> {
    c.validate()?;
    let f = |x: F| x.to_single();
    let over = |field| ConfigError::new(field, Reason::OverCapacity);
    let mut targets = Vec::new();
    for t in c.targets.iter() {
        let m = &t.cov;
        let prior = protocol::TargetPrior {
            mean: [f(t.mean[0]), f(t.mean[1]), f(t.mean[2]), f(t.mean[3])],
            cov: [
                f(m[(0, 0)]),
                f(m[(0, 1)]),
                f(m[(0, 2)]),
                f(m[(0, 3)]),
                f(m[(1, 1)]),
                f(m[(1, 2)]),
                f(m[(1, 3)]),
                f(m[(2, 2)]),
                f(m[(2, 3)]),
                f(m[(3, 3)]),
            ],
        };
        targets.push(prior).map_err(|_| over(Field::Targets))?;
    }
    let mut sensing_zones = Vec::new();
    for z in c.sensing_zones.iter() {
        let zone = protocol::SensingZone {
            mean: [f(z.mean.x), f(z.mean.y)],
            cov: [f(z.cov[(0, 0)]), f(z.cov[(0, 1)]), f(z.cov[(1, 1)])],
            radius_m: f(z.radius),
            eps: f(z.eps),
        };
        sensing_zones
            .push(zone)
            .map_err(|_| over(Field::SensingZones))?;
    }
    let mut comm_zones = Vec::new();
    for z in c.comm_zones.iter() {
        let zone = protocol::CommZone {
            mean: [f(z.mean.x), f(z.mean.y)],
            cov: [f(z.cov[(0, 0)]), f(z.cov[(0, 1)]), f(z.cov[(1, 1)])],
            delta: f(z.delta),
            eps: f(z.eps),
        };
        comm_zones.push(zone).map_err(|_| over(Field::CommZones))?;
    }
    Ok(protocol::Config {
        dt_s: f(c.dt),
        limits: protocol::RobotLimits {
            speed: match c.limits.speed {
                SpeedLimit::Box(u) => protocol::SpeedLimit::Box { u_max_mps: f(u) },
                SpeedLimit::Norm(v) => protocol::SpeedLimit::Norm { v_max_mps: f(v) },
            },
            accel_mps2: c.limits.accel.map(f),
            standoff: c.limits.standoff.map(|s| protocol::Standoff {
                distance_m: f(s.distance),
                eps: f(s.eps),
            }),
            failsafe: protocol::Failsafe {
                mode: match c.limits.failsafe.mode {
                    FailsafeMode::Hold => protocol::FailsafeMode::Hold,
                    FailsafeMode::Retreat => protocol::FailsafeMode::Retreat,
                },
                after_ticks: c.limits.failsafe.after_ticks,
            },
        },
        workspace: c
            .workspace
            .map(|w| [f(w.min.x), f(w.min.y), f(w.max.x), f(w.max.y)]),
        w_trace: f(c.w_trace),
        w_control: f(c.w_control),
        control: match c.control {
            ControlCost::Norm { eta } => protocol::ControlCost::Norm { eta: f(eta) },
            ControlCost::Squared => protocol::ControlCost::Squared,
        },
        sensor: protocol::SensorModel {
            range_peak: f(c.sensor.range_peak),
            range_shape: f(c.sensor.range_shape),
            bearing_peak: f(c.sensor.bearing_peak),
            bearing_shape: f(c.sensor.bearing_shape),
        },
        motion: match c.motion {
            MotionModel::ConstantVelocity => protocol::MotionModel::ConstantVelocity,
            MotionModel::RandomWalk => protocol::MotionModel::RandomWalk,
        },
        process_noise: f(c.process_noise),
        // validate() holds n_robots to MAX_ROBOTS, which protocol holds to ≤ 255.
        n_robots: u8::try_from(c.n_robots).map_err(|_| over(Field::Robots))?,
        targets,
        sensing_zones,
        comm_zones,
        comm_range_m: f(c.comm_range),
        min_separation_m: f(c.min_separation),
        solver: protocol::SolverSettings {
            max_iterations: c.solver.max_iterations,
            tolerance: c.solver.tolerance.map(f),
        },
        belief: match c.belief {
            BeliefMode::Prior => protocol::BeliefMode::Prior,
            BeliefMode::Posterior => protocol::BeliefMode::Posterior,
        },
        jammed: match c.jammed {
            Jammed::Ignore => protocol::JammedPolicy::Ignore,
            Jammed::Rescue => protocol::JammedPolicy::Rescue,
        },
        parked: match c.parked {
            Parked::Stay => protocol::ParkedPolicy::Stay,
            Parked::Pull => protocol::ParkedPolicy::Pull,
        },
    })
}

/// A wire TickInput as the planner's input (robots beyond [`MAX_ROBOTS`] cannot occur: the
/// wire's capacity is the planner's).
pub fn parse_tick<F: Real>(seq: u32, t: &protocol::TickInput) -> TickInput<F> {
    TickInput {
        seq,
        time: F::from_millis(t.time_ms),
        robots: t.robots.iter().map(parse_robot).collect(),
        measurements: t.measurements.iter().map(parse_measurement).collect(),
    }
}

/// [`Planner::tick_from`] on a wire TickInput: the input converted entry by entry as the
/// planner reads it (the same values as [`parse_tick`]), not into a [`TickInput`] first, which
/// would cost its size in stack (docs/PERFORMANCE.md, “Firmware under QEMU”). What
/// [`Kernel::tick_wire`] runs.
pub fn tick_on_wire_input<F: Kernel>(
    planner: &mut Planner<F>,
    seq: u32,
    t: &protocol::TickInput,
) -> Result<TickOutput<F>, TickError> {
    planner.tick_from(
        seq,
        F::from_millis(t.time_ms),
        t.robots.iter().map(parse_robot),
        t.measurements.iter().map(parse_measurement),
    )
}

/// One robot of a wire TickInput as the planner's.
pub fn parse_robot<F: Real>(r: &protocol::RobotInput) -> RobotInput<F> {
    let c = F::from_single;
    RobotInput {
        position: Vector2::new(c(m_from_cm(r.pos_cm[0])), c(m_from_cm(r.pos_cm[1]))),
        velocity: Vector2::new(
            c(mps_from_mm_s(r.vel_mm_s[0])),
            c(mps_from_mm_s(r.vel_mm_s[1])),
        ),
        sensor_ok: r.sensor_ok,
        link_ok: r.link_ok,
    }
}

/// One measurement of a wire TickInput as the planner's.
pub fn parse_measurement<F: Real>(m: &protocol::Measurement) -> MeasurementInput<F> {
    let c = F::from_single;
    MeasurementInput {
        robot: m.robot,
        target: m.target,
        range: c(m_from_range_cm(m.range_cm)),
        bearing: c(m.bearing.to_rad()),
    }
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    reason = "the wire round trip and the default tolerances are exact"
)]
mod tests {
    use super::*;
    use crate::model::Reason;

    fn mission() -> Config<f32> {
        let mut c = Config::new(3, 0.1, 1.5);
        c.workspace = Some(Workspace {
            min: Vector2::new(-5.0, -4.0),
            max: Vector2::new(6.0, 7.0),
        });
        c.control = ControlCost::Norm { eta: 2e-4 };
        c.motion = MotionModel::RandomWalk;
        c.solver.tolerance = Some(1e-5);
        c.targets
            .push(TargetPrior {
                mean: Vector4::new(1.0, 2.0, 0.3, -0.1),
                cov: Matrix4::new(
                    1.0, 0.1, 0.0, 0.0, 0.1, 2.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.05, 0.0, 0.0, 0.05,
                    0.25,
                ),
            })
            .unwrap();
        c.sensing_zones
            .push(SensingZone {
                mean: Vector2::new(3.0, 3.0),
                cov: Matrix2::new(0.2, 0.05, 0.05, 0.1),
                radius: 0.8,
                eps: 0.02,
            })
            .unwrap();
        c.comm_zones
            .push(CommZone {
                mean: Vector2::new(-2.0, 1.0),
                cov: Matrix2::new(0.1, 0.0, 0.0, 0.3),
                delta: 1.2,
                eps: 0.99,
            })
            .unwrap();
        c
    }

    #[test]
    fn an_f32_config_round_trips_exactly() {
        let mut squared = mission();
        squared.control = ControlCost::Squared;
        squared.workspace = None;
        squared.solver.tolerance = None;
        let mut flyable = mission();
        flyable.limits = RobotLimits::flyable();
        flyable.jammed = Jammed::Rescue;
        flyable.parked = Parked::Pull;
        for c in [mission(), squared, flyable] {
            let wire = emit_config(&c).unwrap();
            assert_eq!(parse_config::<f32>(&wire), Ok(c));
        }
    }

    #[test]
    fn an_f64_config_round_trips_to_its_f32_rounding() {
        let c: Config<f64> = mission().cast();
        let mut c64 = c.clone();
        c64.dt = 0.1; // not an f32 value
        let back = parse_config::<f64>(&emit_config(&c64).unwrap()).unwrap();
        assert_eq!(back, c);
        // "No tolerance" stays "no tolerance": each planner applies its own default.
        c64.solver.tolerance = None;
        let wire = emit_config(&c64).unwrap();
        assert_eq!(wire.solver.tolerance, None);
        let f32_planner = parse_config::<f32>(&wire).unwrap();
        let f64_planner = parse_config::<f64>(&wire).unwrap();
        assert_eq!(f32_planner.solver.effective_tolerance(), 1e-6);
        assert_eq!(f64_planner.solver.effective_tolerance(), 1e-8);
    }

    #[test]
    fn an_invalid_config_is_neither_emitted_nor_parsed() {
        let mut c = mission();
        c.sensing_zones[0].eps = 0.7;
        let e = ConfigError::new(Field::SensingEps(0), Reason::OutOfRange);
        assert_eq!(emit_config(&c), Err(e));
        let mut wire = emit_config(&mission()).unwrap();
        wire.sensing_zones[0].eps = 0.7;
        assert_eq!(parse_config::<f32>(&wire), Err(e));
        wire.sensing_zones[0].eps = 0.02;
        wire.n_robots = u8::try_from(MAX_ROBOTS + 1).unwrap();
        assert_eq!(
            parse_config::<f32>(&wire),
            Err(ConfigError::new(Field::Robots, Reason::OverCapacity))
        );
    }
}
