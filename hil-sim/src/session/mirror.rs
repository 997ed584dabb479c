//! The host's mirror of the planner's estimate.
//!
//! The planner reports each target's trace in its telemetry, not its estimate. The host runs
//! the planner's own estimator ([`planner::estimate::Estimator`], in f64) on exactly what the
//! planner received: the quantised TickInput, decoded by [`planner::wire::parse_tick`],
//! and the Config as decoded from the wire. So its estimate is the planner's own for an f64
//! planner and agrees to f32 rounding with an f32 one. `targets.csv` takes the trace from the
//! telemetry and the estimate from the mirror.
//!
//! Under `belief = "posterior"` it also steps the planner's zone belief
//! ([`planner::belief::ZoneBelief::observe`]) on the same reports and positions, so the
//! belief needs no telemetry: `zones.csv` and the belief figure take it from here.

use nalgebra::Vector2;
use planner::belief::ZoneBelief;
use planner::ekf::TargetFilter;
use planner::estimate::Estimator;
use planner::model::{BeliefMode, Config};
use planner::wire::parse_tick;
use protocol::TickInput;

/// The planner's estimator, fed the TickInputs the host sends.
pub(super) struct Mirror {
    config: Config<f64>,
    estimator: Estimator<f64>,
    belief: ZoneBelief<f64>,
    /// The positions of the last tick the estimator accepted (what the planner keeps).
    before: Option<Vec<Vector2<f64>>>,
}

impl Mirror {
    /// At the Config's priors, as a freshly configured planner.
    pub(super) fn new(config: Config<f64>) -> Mirror {
        Mirror {
            estimator: Estimator::new(&config),
            belief: ZoneBelief::of(&config),
            before: None,
            config,
        }
    }

    /// The planner's EKF steps on the TickInput `wire` sent with `seq`: predict to its time,
    /// apply the measurements that pass the planner's entry checks. The wire's positions are
    /// whole centimetres, always finite: every robot's is accepted, as by the planner.
    pub(super) fn update(&mut self, seq: u32, wire: &TickInput) {
        let input = parse_tick::<f64>(seq, wire);
        if !self.estimator.accepts(input.time) {
            return;
        }
        let positions: Vec<Vector2<f64>> = input.robots.iter().map(|r| r.position).collect();
        let sensing = input
            .robots
            .iter()
            .enumerate()
            .filter(|(_, r)| r.sensor_ok)
            .fold(0u32, |mask, (i, _)| mask | 1 << i);
        if self.config.belief == BeliefMode::Posterior {
            let link = input
                .robots
                .iter()
                .enumerate()
                .filter(|(_, r)| r.link_ok)
                .fold(0u32, |mask, (i, _)| mask | 1 << i);
            self.belief.observe(
                &self.config,
                &positions,
                self.before.as_deref(),
                sensing,
                link,
            );
        }
        self.before = Some(positions.clone());
        self.estimator.step(
            &self.config,
            input.time,
            &positions,
            sensing,
            input.measurements.iter().copied(),
        );
    }

    /// The planner's zone belief (the Config's priors under `belief = "prior"`).
    pub(super) fn belief(&self) -> &ZoneBelief<f64> {
        &self.belief
    }

    /// One filter per target.
    pub(super) fn filters(&self) -> &[TargetFilter<f64>] {
        self.estimator.filters()
    }
}
