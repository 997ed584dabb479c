//! The danger zones' truth: where the hostile sensors and the jammers really are, and whom they
//! attack.

use nalgebra::Vector2;

/// A sensing zone's truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueSensingZone {
    /// The hostile sensor's true position (m).
    pub centre: Vector2<f64>,
    /// Disc radius (m).
    pub radius: f64,
}

/// A jammer's truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueCommZone {
    /// The jammer's true position (m).
    pub centre: Vector2<f64>,
    /// δ2.
    pub delta: f64,
}

impl TrueSensingZone {
    /// A robot at `x` is inside the disc: its sensor is damaged (Sec. II-A).
    pub fn damages(&self, x: &Vector2<f64>) -> bool {
        (x - self.centre).norm() <= self.radius
    }
}

impl TrueCommZone {
    /// A robot at `x` whose farthest neighbour is `c_star` away is jammed: `a / c* < δ2`
    /// (eq. 3, 6), with `a` its distance to the jammer. Never without neighbours (`c* = 0`).
    pub fn jams(&self, x: &Vector2<f64>, c_star: f64) -> bool {
        (x - self.centre).norm() < self.delta * c_star
    }
}
