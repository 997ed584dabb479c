//! The target estimates: steps 2–3 of the tick (see [`crate::tick`]).
//!
//! An [`Estimator`] holds one [`TargetFilter`] per target and the time they were last
//! predicted to. Each accepted tick it predicts every filter to the input's time, then applies
//! the measurements that pass the entry checks, in input order. The [`crate::tick::Planner`]
//! runs its tick's EKF through it, and so does the host's mirror of the planner's estimate
//! (hil-sim), so the two cannot drift apart.
//!
//! Every call does a bounded amount of work (at most `MAX_TARGETS` predictions, one update per
//! measurement) and none panics.

use heapless::Vec;
use nalgebra::Vector2;

use crate::capacity::MAX_TARGETS;
use crate::ekf::TargetFilter;
use crate::model::Config;
use crate::Real;

/// One range–bearing measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasurementInput<F> {
    /// Index of the measuring robot in the Config.
    pub robot: u8,
    /// Index of the measured target in the Config.
    pub target: u8,
    /// Range (m).
    pub range: F,
    /// Bearing (rad), world frame.
    pub bearing: F,
}

/// The target filters and the time of their estimate.
#[derive(Clone, Debug)]
pub struct Estimator<F: Real> {
    filters: Vec<TargetFilter<F>, MAX_TARGETS>,
    last_time: Option<F>,
}

impl<F: Real> Estimator<F> {
    /// The config's priors, at no time yet: the first [`Estimator::step`] predicts nothing.
    pub fn new(config: &Config<F>) -> Self {
        Self {
            filters: config.targets.iter().map(TargetFilter::new).collect(),
            last_time: None,
        }
    }

    /// No filters, at no time (until [`Self::reset`]).
    pub const fn empty() -> Self {
        Self {
            filters: Vec::new(),
            last_time: None,
        }
    }

    /// Back to the config's priors, in place (no temporary: the MCU's Config path is short
    /// of stack).
    pub fn reset(&mut self, config: &Config<F>) {
        self.filters.clear();
        for t in config.targets.iter() {
            // Both hold at most MAX_TARGETS.
            let _ = self.filters.push(TargetFilter::new(t));
        }
        self.last_time = None;
    }

    /// One filter per target of the config, in order.
    pub fn filters(&self) -> &[TargetFilter<F>] {
        &self.filters
    }

    /// The time of the estimate (s): the last step's; `None` before the first.
    pub fn last_time(&self) -> Option<F> {
        self.last_time
    }

    /// Whether a step to `time` is allowed: it is finite and later than the last step's.
    pub fn accepts(&self, time: F) -> bool {
        time.finite() && !self.last_time.is_some_and(|t| time <= t)
    }

    /// One tick's estimate, for an input already checked with [`Estimator::accepts`]: every
    /// filter predicted to `time` (not on the first step), then every measurement applied in
    /// order. A measurement is rejected (and counted in the result) when its robot is not one
    /// of `positions`, its target is unknown, its robot's bit in `sensing` is clear (the sensor
    /// is reported broken), its range is not finite or negative, its bearing is not finite, or
    /// the EKF update refuses it ([`TargetFilter::update`]).
    ///
    /// `positions`: each robot's accepted position (m); `sensing`: bit i set when robot i's
    /// sensor works.
    pub fn step(
        &mut self,
        config: &Config<F>,
        time: F,
        positions: &[Vector2<F>],
        sensing: u32,
        measurements: impl Iterator<Item = MeasurementInput<F>>,
    ) -> u16 {
        let (period, motion, q) = (config.dt, config.motion, config.process_noise);
        if let Some(last) = self.last_time {
            let elapsed = time - last;
            for f in self.filters.iter_mut() {
                *f = f.predicted(elapsed, period, motion, q);
            }
        }
        self.last_time = Some(time);
        let mut rejected = 0u16;
        for m in measurements {
            let (ri, ti) = (m.robot as usize, m.target as usize);
            let ok = ri < positions.len()
                && ti < self.filters.len()
                && sensing & (1 << ri) != 0
                && m.range.finite()
                && m.range >= F::zero()
                && m.bearing.finite();
            if !(ok && self.filters[ti].update(&config.sensor, &positions[ri], m.range, m.bearing))
            {
                rejected = rejected.saturating_add(1);
            }
        }
        rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Vector4};

    use crate::model::TargetPrior;

    fn config() -> Config<f64> {
        let mut c = Config::<f64>::new(2, 0.1, 1.0);
        for x in [0.0, 5.0] {
            c.targets
                .push(TargetPrior {
                    mean: Vector4::new(x, 1.0, 0.5, 0.0),
                    cov: Matrix4::identity(),
                })
                .unwrap();
        }
        c
    }

    fn m(robot: u8, target: u8, range: f64, bearing: f64) -> MeasurementInput<f64> {
        MeasurementInput {
            robot,
            target,
            range,
            bearing,
        }
    }

    #[test]
    fn the_first_step_predicts_nothing_and_later_ones_predict_by_the_elapsed_time() {
        let c = config();
        let mut e = Estimator::new(&c);
        let prior = e.filters()[0];
        assert!(e.accepts(0.0));
        assert_eq!(e.step(&c, 0.0, &[], 0, core::iter::empty()), 0);
        assert_eq!(e.filters()[0], prior);
        assert!(!e.accepts(0.0) && !e.accepts(-1.0) && !e.accepts(f64::NAN));
        assert!(e.accepts(0.3));
        e.step(&c, 0.3, &[], 0, core::iter::empty());
        assert_eq!(
            e.filters()[0],
            prior.predicted(0.3, c.dt, c.motion, c.process_noise)
        );
        assert_eq!(e.last_time(), Some(0.3));
        e.reset(&c);
        assert_eq!((e.filters()[0], e.last_time()), (prior, None));
    }

    #[test]
    fn a_measurement_failing_an_entry_check_is_counted_and_changes_nothing() {
        let c = config();
        let mut e = Estimator::new(&c);
        let positions = [Vector2::new(0.0, 0.0), Vector2::new(5.0, 0.0)];
        let bad = [
            m(2, 0, 1.0, 0.0),           // unknown robot
            m(0, 2, 1.0, 0.0),           // unknown target
            m(1, 0, 1.0, 0.0),           // robot 1's sensor is broken
            m(0, 0, f64::NAN, 0.0),      // range not finite
            m(0, 0, -0.5, 0.0),          // negative range
            m(0, 0, 1.0, f64::INFINITY), // bearing not finite
        ];
        let before = [e.filters()[0], e.filters()[1]];
        assert_eq!(e.step(&c, 0.0, &positions, 0b01, bad.into_iter()), 6);
        assert_eq!(e.filters(), &before[..]);
        // A good one is applied: the trace falls.
        let good = m(0, 0, 1.0, core::f64::consts::FRAC_PI_2);
        assert_eq!(e.step(&c, 0.1, &positions, 0b01, [good].into_iter()), 0);
        let predicted = before[0].predicted(0.1, c.dt, c.motion, c.process_noise);
        assert!(e.filters()[0].position_trace() < predicted.position_trace());
    }
}
