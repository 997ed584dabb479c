//! A fixed rate in the loop (`--realtime`): the world sends its TickInputs at dt, the way
//! robots send their state, and a tick's answer has a deadline.
//!
//! Without pacing the world sends its next TickInput as soon as an answer arrives, so no run
//! ever tests a deadline. With it:
//!
//! - **Drift-free schedule.** Tick k is due at `t₀ + k·dt`, with t₀ the first tick's start, not
//!   at "the previous start + dt": a late tick does not push the ones after it. A tick whose due
//!   time has already passed (the previous one ran long, e.g. a session resync) starts at once;
//!   its lateness shows in the statistics.
//! - **Deadline.** Tick k's answer must arrive before tick k + 1 is due, `t₀ + (k + 1)·dt` (or
//!   the answer timeout, if that comes first). An answer later than that is a *deadline miss*:
//!   the tick is treated like one without an answer (every robot applies its failsafe) and the
//!   late answer, when it comes, is dropped as a stale reply.
//! - **Jitter.** Per tick, the start's lateness (actual − due) and the period (this start − the
//!   previous one) are kept in µs in [`Quantiles`] (the report's), whose memory does not grow
//!   with the run.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::stats::Quantiles;

/// The drift-free ticker of a paced run and its statistics.
#[derive(Debug, Clone)]
pub struct Pacer {
    period: Duration,
    /// Tick 0's start; `None` before it.
    t0: Option<Instant>,
    /// The previous tick's start.
    last: Option<Instant>,
    /// Ticks done so far.
    ticks: u32,
    lateness_us: Quantiles,
    period_us: Quantiles,
    deadline_misses: u32,
}

/// A paced tick: when it was due and when its answer is due.
#[derive(Debug, Clone, Copy)]
pub struct Slot {
    /// When the tick was due, `t₀ + k·dt`.
    pub due: Instant,
    /// When the tick started (after the wait).
    pub started: Instant,
    /// When the next tick is due: this tick's answer deadline.
    pub deadline: Instant,
}

impl Pacer {
    /// A ticker at `period` (the scenario's dt).
    pub fn new(period: Duration) -> Pacer {
        Pacer {
            period,
            t0: None,
            last: None,
            ticks: 0,
            lateness_us: Quantiles::default(),
            period_us: Quantiles::default(),
            deadline_misses: 0,
        }
    }

    /// Waits until the next tick is due (at once for the first) and starts it.
    pub fn wait(&mut self) -> Slot {
        let now = Instant::now();
        let t0 = *self.t0.get_or_insert(now);
        let due = t0 + self.period * self.ticks;
        if let Some(left) = due.checked_duration_since(now) {
            std::thread::sleep(left);
        }
        let started = Instant::now();
        self.lateness_us
            .push(micros_f64(started.saturating_duration_since(due)));
        if let Some(last) = self.last {
            self.period_us.push(micros_f64(started - last));
        }
        self.last = Some(started);
        self.ticks += 1;
        Slot {
            due,
            started,
            deadline: due + self.period,
        }
    }

    /// Counts a tick whose answer missed its deadline.
    pub fn missed(&mut self) {
        self.deadline_misses += 1;
    }

    /// The statistics so far.
    pub fn summary(&self) -> PacingSummary {
        let period_us = micros(self.period);
        let (mut lateness, mut period) = (self.lateness_us.clone(), self.period_us.clone());
        let max = |q: &Quantiles| whole(q.max()).unwrap_or(0);
        let period_p1 = whole(period.percentile(1.0));
        let period_max = max(&period);
        PacingSummary {
            period_us,
            ticks: self.ticks,
            deadline_misses: self.deadline_misses,
            start_lateness_us: Spread {
                p50: whole(lateness.percentile(50.0)),
                p99: whole(lateness.percentile(99.0)),
                max: max(&lateness),
            },
            period_jitter_us: PeriodJitter {
                period_p1,
                period_p50: whole(period.percentile(50.0)),
                period_p99: whole(period.percentile(99.0)),
                period_max,
                worst: period_p1
                    .map(|p1| p1.abs_diff(period_us).max(period_max.abs_diff(period_us))),
            },
        }
    }
}

/// A statistic of whole µs back as an integer; `None` without samples (NaN).
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "whole, non-negative µs below 2^53, pushed as u64"
)]
fn whole(x: f64) -> Option<u64> {
    x.is_finite().then_some(x as u64)
}

#[allow(clippy::cast_precision_loss, reason = "µs below 2^53: 285 years")]
fn micros_f64(d: Duration) -> f64 {
    micros(d) as f64
}

fn micros(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}

/// How a paced run kept its rate (summary.json `pacing`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PacingSummary {
    /// The tick period dt (µs).
    pub period_us: u64,
    /// Ticks paced.
    pub ticks: u32,
    /// Ticks whose answer was not there by the next tick's due time: treated as no answer.
    pub deadline_misses: u32,
    /// How late each tick started after its due time `t₀ + k·dt` (µs).
    pub start_lateness_us: Spread,
    /// The period between consecutive tick starts (µs) and its worst deviation from dt.
    pub period_jitter_us: PeriodJitter,
}

/// Nearest-rank percentiles and the maximum (µs; exact up to 8192 ticks, within 0.1 % above:
/// [`Quantiles`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Spread {
    /// Median; `null` without ticks.
    pub p50: Option<u64>,
    /// 99th percentile; `null` without ticks.
    pub p99: Option<u64>,
    /// Maximum, exact.
    pub max: u64,
}

/// The measured tick period (µs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PeriodJitter {
    /// 1st percentile of the period.
    pub period_p1: Option<u64>,
    /// Median period.
    pub period_p50: Option<u64>,
    /// 99th percentile of the period.
    pub period_p99: Option<u64>,
    /// Longest period, exact.
    pub period_max: u64,
    /// The larger of |p1 − dt| and |max − dt|: how far a period strayed from dt, the 1 % of
    /// shortest periods left out (a late tick followed by an on-time one is short by its
    /// lateness).
    pub worst: Option<u64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_does_not_drift_after_a_late_tick() {
        let period = Duration::from_millis(20);
        let mut p = Pacer::new(period);
        let first = p.wait();
        // A tick that runs 2.5 periods long: the next two due times have passed.
        std::thread::sleep(period * 5 / 2);
        let late = p.wait();
        let next = p.wait();
        let after = p.wait();
        // Due times stay on the grid t₀ + k·dt: the deadlines are exact multiples.
        let t0 = first.due;
        assert_eq!(first.deadline, t0 + period);
        assert_eq!(late.deadline, t0 + period * 2);
        assert_eq!(next.deadline, t0 + period * 3);
        assert_eq!(after.deadline, t0 + period * 4);
        // Tick 3 was due at t₀ + 3·dt; the late tick 1 started at about t₀ + 2.5·dt and did
        // not move it.
        assert!(after.started >= t0 + period * 3);
        assert_eq!(after.due, t0 + period * 3);
        assert_eq!(p.summary().ticks, 4);
        assert!(p.summary().start_lateness_us.max >= 30_000);
    }
}
