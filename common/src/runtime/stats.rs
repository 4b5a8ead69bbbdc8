//! Timing statistics of the control loops without allocation per sample: a fixed histogram
//! of durations (50 ns bins up to 20 ms, then an overflow count), allocated once.

use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Bin width, ns.
const BIN_NS: u64 = 50;
/// Number of bins (20 ms of range).
const BINS: usize = 400_000;

/// A duration histogram; [`Histogram::record`] never allocates.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u32]>,
    count: u64,
    overflow: u64,
    max_ns: u64,
    sum_ns: u128,
}

/// p50 / p99 / max of a histogram, in microseconds (`count` samples; all zero when empty).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples recorded.
    pub count: u64,
    /// Median, us (bin centre, 0.05 us resolution).
    pub p50: f64,
    /// 99th percentile, us.
    pub p99: f64,
    /// Largest sample, us (exact).
    pub max: f64,
    /// Mean, us.
    pub mean: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram (allocates its bins, 1.6 MB, once).
    pub fn new() -> Self {
        Self {
            bins: vec![0u32; BINS].into_boxed_slice(),
            count: 0,
            overflow: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Adds one sample. No allocation.
    #[inline]
    pub fn record(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.count += 1;
        self.sum_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
        match usize::try_from(ns / BIN_NS)
            .ok()
            .and_then(|i| self.bins.get_mut(i))
        {
            Some(bin) => *bin = bin.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q`-quantile (`0 < q <= 1`), us; the max when it falls into the overflow.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, n) in self.bins.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= rank {
                let centre = (i as u64 * BIN_NS) as f64 + 0.5 * BIN_NS as f64;
                return (centre.min(self.max_ns as f64)) * 1e-3;
            }
        }
        self.max_ns as f64 * 1e-3
    }

    /// p50 / p99 / max / mean.
    pub fn percentiles(&self) -> Percentiles {
        if self.count == 0 {
            return Percentiles::default();
        }
        Percentiles {
            count: self.count,
            p50: self.quantile_us(0.50),
            p99: self.quantile_us(0.99),
            max: self.max_ns as f64 * 1e-3,
            mean: self.sum_ns as f64 / self.count as f64 * 1e-3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert!((p.p50 - 500.0).abs() < 0.1, "{p:?}");
        assert!((p.p99 - 990.0).abs() < 0.1, "{p:?}");
        assert!((p.max - 1000.0).abs() < 1e-9);
        assert!((p.mean - 500.5).abs() < 1e-6);
    }

    #[test]
    fn overflow_reports_the_max() {
        let mut h = Histogram::new();
        h.record(Duration::from_millis(50));
        assert!((h.percentiles().p99 - 50_000.0).abs() < 1e-9);
        assert_eq!(Histogram::new().percentiles(), Percentiles::default());
    }
}
