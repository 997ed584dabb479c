//! A TickInput for the wire-session tests (the planner's `serve_session.rs`, the system tests'
//! `forgery.rs`): three robots at rest, each measuring one target exactly.

use protocol::units::{cm_from_m, range_cm_from_m};
use protocol::{Bearing, Measurement, RobotInput, TickInput};

/// Tick `k` (time 100·k ms) of three robots at rest at x = −1, 0, 1 m on y = −0.5 m, sensors
/// and links up, each with an exact range and bearing to target 0 at `target` (m).
pub fn three_robots_measuring(k: u32, target: [f32; 2]) -> TickInput {
    let mut t = TickInput {
        time_ms: 100 * k,
        ..TickInput::default()
    };
    for (i, x) in [-1.0f32, 0.0, 1.0].iter().enumerate() {
        t.robots
            .push(RobotInput {
                pos_cm: [cm_from_m(*x), cm_from_m(-0.5)],
                vel_mm_s: [0, 0],
                sensor_ok: true,
                link_ok: true,
            })
            .expect("3 robots fit the tick");
        let (dx, dy) = (target[0] - x, target[1] + 0.5);
        t.measurements
            .push(Measurement {
                robot: u8::try_from(i).expect("robot index below 3"),
                target: 0,
                range_cm: range_cm_from_m((dx * dx + dy * dy).sqrt()),
                bearing: Bearing::from_rad(dy.atan2(dx)),
            })
            .expect("3 measurements fit the tick");
    }
    t
}
