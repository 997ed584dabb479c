//! One tick's frames: the wire TickInput of an observation, and its exchange with the planner.

use std::time::Instant;

use protocol::units::{cm_from_m, mm_s_from_mps, range_cm_from_m};
use protocol::{Bearing, Message, Nack, RobotInput, TickInput, TickOutput};

use crate::link::{Link, LinkError};
use crate::world::Observation;

/// The wire TickInput of an observation (positions in cm, ranges in cm, quantised bearings).
#[allow(
    clippy::cast_possible_truncation,
    reason = "the wire's quantisers take f32, as on the firmware: rounding to f32 first is deliberate"
)]
pub fn tick_input(obs: &Observation, dt_ms: u32) -> TickInput {
    let mut t = TickInput {
        time_ms: obs.tick.saturating_mul(dt_ms),
        ..TickInput::default()
    };
    for r in &obs.robots {
        // The scenario holds at most MAX_ROBOTS robots.
        let _ = t.robots.push(RobotInput {
            pos_cm: [
                cm_from_m(r.position.x as f32),
                cm_from_m(r.position.y as f32),
            ],
            vel_mm_s: [
                mm_s_from_mps(r.velocity.x as f32),
                mm_s_from_mps(r.velocity.y as f32),
            ],
            sensor_ok: r.sensor_ok,
            link_ok: r.link_ok_reported,
        });
    }
    for m in &obs.measurements {
        let _ = t.measurements.push(protocol::Measurement {
            robot: m.robot,
            target: m.target,
            range_cm: range_cm_from_m(m.range as f32),
            bearing: Bearing::from_rad(m.bearing as f32),
        });
    }
    t
}

/// How the planner answered one TickInput.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// Its TickOutput.
    Output(TickOutput),
    /// A Nack.
    Refused(Nack),
    /// Nothing answered it within the timeout.
    Missed,
    /// The link closed and the planner was restarted, its session set up again: the tick went
    /// unanswered. What became of the old planner.
    Restarted(String),
}

impl Reply {
    /// The TickOutput, if the planner sent one.
    pub fn output(&self) -> Option<&TickOutput> {
        match self {
            Reply::Output(out) => Some(out),
            _ => None,
        }
    }
}

/// One tick's TickInput out and its answer back: [`Reply::Missed`] when nothing answered it
/// before `deadline`. Answers to other frames are dropped and counted in `stale`.
pub(super) fn exchange(
    link: &mut dyn Link,
    tick_seq: u32,
    wire: &TickInput,
    deadline: Instant,
    stale: &mut u32,
) -> Result<Reply, LinkError> {
    link.send(tick_seq, &Message::TickInput(wire.clone()))?;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match link.recv(left) {
            Ok((h, _)) if h.seq != tick_seq => *stale += 1,
            Ok((_, Message::TickOutput(out))) => return Ok(Reply::Output(out)),
            Ok((_, Message::Nack(n))) => return Ok(Reply::Refused(n)),
            Ok(_) => *stale += 1,
            Err(LinkError::Timeout) => return Ok(Reply::Missed),
            Err(e) => return Err(e),
        }
    }
}
