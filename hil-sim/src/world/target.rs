//! A target's truth and its motion.

use nalgebra::{Vector2, Vector4};
use rand_chacha::ChaCha8Rng;

use super::random::normal2;
use crate::scenario::TargetMotion;

/// A target's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Position (m).
    pub position: Vector2<f64>,
    /// Velocity (m/s) over the last step (the start velocity before the first).
    pub velocity: Vector2<f64>,
    motion: TargetMotion,
}

impl Target {
    /// At the state `x` = [px, py, vx, vy] (m, m/s), moving by `motion`.
    pub(super) fn new(x: Vector4<f64>, motion: TargetMotion) -> Target {
        Target {
            position: Vector2::new(x[0], x[1]),
            velocity: Vector2::new(x[2], x[3]),
            motion,
        }
    }

    /// One period `dt` (s) of its motion; a random walk draws from `rng`.
    pub(super) fn advance(&mut self, dt: f64, rng: &mut ChaCha8Rng) {
        let before = self.position;
        match self.motion {
            TargetMotion::Line { velocity } => self.position += Vector2::from(velocity) * dt,
            TargetMotion::Circle { centre, speed } => {
                let c = Vector2::from(centre);
                let r = self.position - c;
                let radius = r.norm();
                let angle = r.y.atan2(r.x) + speed * dt / radius;
                self.position = c + Vector2::new(angle.cos(), angle.sin()) * radius;
            }
            TargetMotion::RandomWalk { sigma } => {
                self.position += normal2(rng) * (sigma * dt);
            }
        }
        self.velocity = (self.position - before) / dt;
    }
}
