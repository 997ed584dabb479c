//! Streaming statistics in bounded memory, for the figures of a run of any length: the run's
//! summary is computed tick by tick as the run goes ([`crate::report::output::SummaryAcc`]),
//! never from stored per-tick vectors.
//!
//! - [`Quantiles`]: nearest-rank percentiles. Exact (every sample kept and sorted) up to
//!   [`Quantiles::EXACT_CAP`] (8192) samples; beyond that a histogram of relative resolution
//!   2⁻¹⁰ (buckets of equal sign, exponent and first ten mantissa bits): the percentile is then
//!   the largest sample of the bucket that holds the rank, at most 0.098 % above the exact one,
//!   and exact for whole numbers below 2048 (iterations, µs), which have a bucket each.
//! - [`Mean`]: the mean of the finite samples, summed in order (bit for bit the sum of a loop).
//! - [`LastHalfMean`]: the mean over the last half of the ticks of a run whose end is not known
//!   in advance (a run stopped by Ctrl-C).

use std::collections::BTreeMap;

/// Nearest-rank percentile of `v` (sorted in place); NaN for an empty slice.
#[allow(
    clippy::cast_possible_truncation,
    reason = "the rank saturates (NaN to 0) and is clamped to 1..=len right after"
)]
pub fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

/// Nearest-rank percentiles of a stream of samples, in bounded memory (module docs).
#[derive(Debug, Clone, Default)]
pub struct Quantiles {
    /// Every sample, while there are at most [`Self::EXACT_CAP`] and no histogram.
    exact: Vec<f64>,
    /// Key (ordered bits of the sample, cut to ten mantissa bits) → (count, largest sample).
    buckets: BTreeMap<u64, (u64, f64)>,
    n: u64,
    max: f64,
}

/// Mantissa bits kept in a histogram key: relative bucket width 2⁻¹⁰.
const MANTISSA_BITS: u32 = 10;

/// The sample's bits, ordered as the samples are (`f64::total_cmp`), cut to the bucket.
fn bucket_key(x: f64) -> u64 {
    let b = x.to_bits();
    let ordered = if b >> 63 == 1 { !b } else { b | (1 << 63) };
    ordered >> (52 - MANTISSA_BITS)
}

impl Quantiles {
    /// Samples kept exactly (8 bytes each: 64 KiB); beyond, the histogram (exact too for
    /// whole numbers below 2048, each of which has a bucket of its own).
    pub const EXACT_CAP: usize = 1 << 13;

    /// No samples.
    pub fn new() -> Quantiles {
        Quantiles::default()
    }

    /// Adds a sample.
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        self.max = if self.n == 1 { x } else { self.max.max(x) };
        if self.buckets.is_empty() && self.exact.len() < Self::EXACT_CAP {
            self.exact.push(x);
            return;
        }
        for v in std::mem::take(&mut self.exact) {
            self.bucket(v);
        }
        self.bucket(x);
    }

    fn bucket(&mut self, x: f64) {
        let e = self.buckets.entry(bucket_key(x)).or_insert((0, x));
        e.0 += 1;
        e.1 = e.1.max(x);
    }

    /// Samples seen.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Whether the percentiles are exact (no more than [`Self::EXACT_CAP`] samples).
    pub fn is_exact(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The largest sample; NaN without samples.
    pub fn max(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.max
        }
    }

    /// The nearest-rank `p`-th percentile (as [`percentile`]); NaN without samples.
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_precision_loss,
        reason = "the rank saturates and is clamped to 1..=n right after; n < 2^53"
    )]
    pub fn percentile(&mut self, p: f64) -> f64 {
        if self.buckets.is_empty() {
            return percentile(&mut self.exact, p);
        }
        let rank = (((p / 100.0) * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for &(count, max) in self.buckets.values() {
            seen += count;
            if seen >= rank {
                return max;
            }
        }
        self.max
    }
}

/// The mean of the finite samples, added in the order they come; NaN without any.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Mean {
    /// Their sum.
    pub sum: f64,
    /// How many.
    pub n: u64,
}

impl Mean {
    /// Adds `x` if it is finite.
    pub fn push(&mut self, x: f64) {
        if x.is_finite() {
            self.sum += x;
            self.n += 1;
        }
    }

    /// The mean; NaN without samples.
    #[allow(clippy::cast_precision_loss, reason = "n < 2^53")]
    pub fn mean(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        }
    }
}

/// The mean of the finite samples of ticks n/2 … n − 1, for a run of n ticks that may end
/// before the `planned` ticks.
///
/// A run that goes its planned length is exact: ticks from planned/2 on are summed in order.
/// A shorter run (stopped early) takes the difference of the running sum and its value at the
/// start of tick n/2, kept for every tick up to [`Self::CHECKPOINTS`] ticks; beyond that the
/// checkpoints thin out (every second one dropped when they are full), so that the window of
/// a stopped run of n > 4096 ticks may begin up to n/4096 ticks before n/2.
#[derive(Debug, Clone)]
pub struct LastHalfMean {
    planned_from: u64,
    exact: Mean,
    total: Mean,
    /// The running sum at ticks 0, stride, 2·stride, …
    checkpoints: Vec<Mean>,
    stride: u64,
    ticks: u64,
}

impl LastHalfMean {
    /// Checkpoints kept (16 bytes each: 64 KiB).
    pub const CHECKPOINTS: usize = 1 << 12;

    /// For a run planned to go `planned` ticks.
    pub fn new(planned: u64) -> LastHalfMean {
        LastHalfMean {
            planned_from: planned / 2,
            exact: Mean::default(),
            total: Mean::default(),
            checkpoints: Vec::new(),
            stride: 1,
            ticks: 0,
        }
    }

    /// Adds one tick's samples.
    pub fn push_tick(&mut self, samples: impl Iterator<Item = f64>) {
        if self.ticks.is_multiple_of(self.stride) {
            if self.checkpoints.len() == Self::CHECKPOINTS {
                self.stride *= 2;
                let kept: Vec<Mean> = self.checkpoints.iter().step_by(2).copied().collect();
                self.checkpoints = kept;
            }
            if self.ticks.is_multiple_of(self.stride) {
                self.checkpoints.push(self.total);
            }
        }
        let from_here = self.ticks >= self.planned_from;
        for x in samples {
            self.total.push(x);
            if from_here {
                self.exact.push(x);
            }
        }
        self.ticks += 1;
    }

    /// The mean over the last half of the ticks pushed so far ([`LastHalfMean`]).
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the index is below the number of checkpoints, a usize"
    )]
    pub fn mean(&self) -> f64 {
        if self.ticks / 2 == self.planned_from {
            // The window starts where the exact sum does.
            return self.exact.mean();
        }
        let from = self.ticks / 2;
        let at = ((from / self.stride) as usize).min(self.checkpoints.len().saturating_sub(1));
        let before = self.checkpoints.get(at).copied().unwrap_or_default();
        Mean {
            sum: self.total.sum - before.sum,
            n: self.total.n - before.n,
        }
        .mean()
    }
}

#[cfg(test)]
#[allow(
    clippy::float_cmp,
    clippy::cast_precision_loss,
    reason = "percentiles are samples, exactly; small counts"
)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(percentile(&mut v, 50.0), 50.0);
        assert_eq!(percentile(&mut v, 99.0), 99.0);
        assert_eq!(percentile(&mut v, 100.0), 100.0);
        assert_eq!(percentile(&mut [3.0], 99.0), 3.0);
        assert!(percentile(&mut [], 50.0).is_nan());
    }

    #[test]
    fn quantiles_are_exact_up_to_the_cap_and_within_the_resolution_beyond() {
        let mut q = Quantiles::new();
        let mut all = Vec::new();
        // A deterministic spread over three decades, with repeats and zeros.
        let mut x: u64 = 12345;
        for _ in 0..Quantiles::EXACT_CAP {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = ((x >> 33) % 100_000) as f64 / 100.0;
            q.push(v);
            all.push(v);
        }
        assert!(q.is_exact());
        for p in [50.0, 99.0, 100.0] {
            assert_eq!(q.percentile(p), percentile(&mut all.clone(), p));
        }
        for _ in 0..3 * Quantiles::EXACT_CAP {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = ((x >> 33) % 100_000) as f64 / 100.0;
            q.push(v);
            all.push(v);
        }
        assert!(!q.is_exact());
        assert_eq!(q.count(), all.len() as u64);
        for p in [1.0, 50.0, 99.0, 100.0] {
            let exact = percentile(&mut all.clone(), p);
            let got = q.percentile(p);
            assert!(
                got >= exact && got <= exact * (1.0 + 1.0 / 1024.0),
                "p{p}: {got} vs {exact}"
            );
            assert!(all.contains(&got), "a percentile is a sample");
        }
        assert_eq!(q.max(), all.iter().copied().fold(0.0, f64::max));
        assert!(Quantiles::new().percentile(50.0).is_nan());
    }

    #[test]
    fn the_last_half_is_exact_for_a_full_run_and_for_a_stopped_one() {
        let trace = |k: u64| [k as f64 * 0.5, f64::NAN, 1.0 / (k as f64 + 1.0)];
        let direct = |n: u64| {
            let mut m = Mean::default();
            for k in n / 2..n {
                trace(k).into_iter().for_each(|x| m.push(x));
            }
            m.mean()
        };
        for (planned, run) in [(300, 300), (301, 301), (300, 137), (10, 1), (4, 0)] {
            let mut h = LastHalfMean::new(planned);
            for k in 0..run {
                h.push_tick(trace(k).into_iter());
            }
            let (got, want) = (h.mean(), direct(run));
            if run == 0 {
                assert!(got.is_nan());
            } else if run == planned {
                assert_eq!(got, want, "{planned}/{run}");
            } else {
                assert!((got - want).abs() <= 1e-12 * want.abs(), "{planned}/{run}");
            }
        }
        // A stopped run longer than the checkpoints: the window begins at most n/4096 early.
        let n = 3 * LastHalfMean::CHECKPOINTS as u64 + 7;
        let mut h = LastHalfMean::new(10 * n);
        for k in 0..n {
            h.push_tick(std::iter::once(if k < n / 2 { 0.0 } else { 1.0 }));
        }
        let early = (n / 2) % h.stride;
        let want = (n - n / 2) as f64 / (n - n / 2 + early) as f64;
        assert_eq!(h.mean(), want);
        assert!(early < h.stride && h.stride <= 4);
    }
}
