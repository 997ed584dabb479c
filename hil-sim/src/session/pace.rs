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
//!   the tick is treated like one without an answer (every robot stops, the failsafe) and the
//!   late answer, when it comes, is dropped as a stale reply.
//! - **Jitter.** Per tick, the start's lateness (actual − due) and the period (this start − the
//!   previous one) are kept in [`Quantiles`], whose memory does not grow with the run.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::Serialize;

/// Quantiles of non-negative whole values (µs here), in bounded memory: each value is kept at
/// three significant digits (exact below 1 000, a relative error below 0.1 % above), so the
/// histogram holds at most 900 distinct keys per decade, whatever the number of values.
#[derive(Debug, Clone, Default)]
pub struct Quantiles {
    counts: BTreeMap<u64, u64>,
    n: u64,
    max: u64,
}

impl Quantiles {
    /// `v` rounded down to three significant digits.
    fn key(v: u64) -> u64 {
        let mut scale = 1;
        while v / scale >= 1000 {
            scale *= 10;
        }
        v / scale * scale
    }

    /// Counts one value.
    pub fn push(&mut self, v: u64) {
        *self.counts.entry(Self::key(v)).or_default() += 1;
        self.n += 1;
        self.max = self.max.max(v);
    }

    /// Values counted.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether none was counted.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The nearest-rank `p`-th percentile (0 < p ≤ 100), at three significant digits; `None`
    /// without values.
    pub fn percentile(&self, p: f64) -> Option<u64> {
        if self.n == 0 {
            return None;
        }
        // Nearest rank: the ⌈p/100 · n⌉-th smallest, at least the first.
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "a rank in 1..=n, clamped"
        )]
        let rank = ((p / 100.0 * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        self.counts.iter().find_map(|(&k, &c)| {
            seen += c;
            (seen >= rank).then_some(k)
        })
    }

    /// The largest value, exact; 0 without values.
    pub fn max(&self) -> u64 {
        self.max
    }
}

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
            .push(micros(started.saturating_duration_since(due)));
        if let Some(last) = self.last {
            self.period_us.push(micros(started - last));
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
        PacingSummary {
            period_us,
            ticks: self.ticks,
            deadline_misses: self.deadline_misses,
            start_lateness_us: Spread {
                p50: self.lateness_us.percentile(50.0),
                p99: self.lateness_us.percentile(99.0),
                max: self.lateness_us.max(),
            },
            period_jitter_us: PeriodJitter {
                period_p1: self.period_us.percentile(1.0),
                period_p50: self.period_us.percentile(50.0),
                period_p99: self.period_us.percentile(99.0),
                period_max: self.period_us.max(),
                worst: self.period_us.percentile(1.0).map(|p1| {
                    p1.abs_diff(period_us)
                        .max(self.period_us.max().abs_diff(period_us))
                }),
            },
        }
    }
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

/// Nearest-rank percentiles and the maximum (µs; percentiles at three significant digits).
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
    fn quantiles_are_exact_below_a_thousand_and_within_a_tenth_of_a_percent_above() {
        let mut q = Quantiles::default();
        for v in 1..=999 {
            q.push(v);
        }
        assert_eq!(q.percentile(50.0), Some(500));
        assert_eq!(q.percentile(100.0), Some(999));
        assert_eq!(q.percentile(0.01), Some(1));
        let mut big = Quantiles::default();
        for v in [123_456, 123_999, 99_999_999] {
            big.push(v);
        }
        assert_eq!(big.percentile(1.0), Some(123_000));
        assert_eq!(big.percentile(100.0), Some(99_900_000));
        assert_eq!(big.max(), 99_999_999);
        assert_eq!(Quantiles::default().percentile(50.0), None);
    }

    #[test]
    fn quantiles_memory_is_bounded_by_the_digits_not_the_count() {
        let mut q = Quantiles::default();
        for v in 0..1_000_000u64 {
            q.push(100_000 + v % 50_000);
        }
        // 100 000..150 000 at three significant digits: 100, 101, …, 149 thousand.
        assert_eq!(q.counts.len(), 50);
        assert_eq!(q.len(), 1_000_000);
    }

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
