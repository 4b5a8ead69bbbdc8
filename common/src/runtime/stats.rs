//! Latency statistics of the control loops: an HDR histogram (the `hdrhistogram` crate) of
//! durations in nanoseconds, 1 ns to 60 s at three significant digits, allocated once;
//! recording never allocates.

use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Largest duration kept exactly, ns (60 s); longer ones are recorded as this.
const MAX_NS: u64 = 60_000_000_000;

/// A duration histogram; [`LatencyHistogram::record`] never allocates.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    hist: hdrhistogram::Histogram<u64>,
    max_ns: u64,
    sum_ns: u128,
}

/// Percentiles of a histogram, in microseconds (`count` samples; all zero when empty).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Samples recorded.
    pub count: u64,
    /// Median, us (three significant digits).
    pub p50: f64,
    /// 90th percentile, us.
    pub p90: f64,
    /// 99th percentile, us.
    pub p99: f64,
    /// 99.9th percentile, us.
    pub p999: f64,
    /// Largest sample, us (exact).
    pub max: f64,
    /// Mean, us (exact).
    pub mean: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram (allocates its counts, about 300 kB, once).
    pub fn new() -> Self {
        let hist = hdrhistogram::Histogram::new_with_bounds(1, MAX_NS, 3)
            .expect("1 ns ..= 60 s at 3 significant digits is a valid HDR histogram");
        Self {
            hist,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Adds one sample. No allocation.
    #[inline]
    pub fn record(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
        self.hist.saturating_record(ns.clamp(1, MAX_NS));
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The `q`-quantile (`0 < q <= 1`), us.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.hist.is_empty() {
            return 0.0;
        }
        let v = self.hist.value_at_quantile(q.clamp(0.0, 1.0));
        (v.min(self.max_ns)) as f64 * 1e-3
    }

    /// The distribution as `[us, fraction of samples at or below]`, at the upper edges of
    /// log-spaced buckets (5 % apart, from 50 ns up to the largest sample), starting at the last
    /// empty bucket before the first sample: a step-like curve of a few hundred points for a
    /// loop's range. Empty when nothing was recorded.
    pub fn cdf(&self) -> Vec<[f64; 2]> {
        let total = self.hist.len();
        if total == 0 {
            return Vec::new();
        }
        let mut out: Vec<[f64; 2]> = Vec::new();
        let mut seen = 0u64;
        for v in self.hist.iter_log(50, 1.05) {
            seen += v.count_since_last_iteration();
            let point = [
                (v.value_iterated_to().min(self.max_ns)) as f64 * 1e-3,
                seen as f64 / total as f64,
            ];
            // Keep one zero point before the first sample, none before it.
            if point[1] == 0.0 && out.last().is_some_and(|p| p[1] == 0.0) {
                out.pop();
            }
            out.push(point);
        }
        if out.last().is_none_or(|p| p[1] < 1.0) {
            out.push([self.max_ns as f64 * 1e-3, 1.0]);
        }
        out
    }

    /// The percentiles.
    pub fn percentiles(&self) -> Percentiles {
        let count = self.count();
        if count == 0 {
            return Percentiles::default();
        }
        Percentiles {
            count,
            p50: self.quantile_us(0.50),
            p90: self.quantile_us(0.90),
            p99: self.quantile_us(0.99),
            p999: self.quantile_us(0.999),
            max: self.max_ns as f64 * 1e-3,
            mean: self.sum_ns as f64 / count as f64 * 1e-3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        // Three significant digits: within 0.1 % of the exact order statistic.
        for (got, want) in [
            (p.p50, 500.0),
            (p.p90, 900.0),
            (p.p99, 990.0),
            (p.p999, 999.0),
        ] {
            assert!(
                (got - want).abs() <= 1e-3 * want + 1e-9,
                "{got} vs {want}: {p:?}"
            );
        }
        assert!((p.max - 1000.0).abs() < 1e-9);
        assert!((p.mean - 500.5).abs() < 1e-6);
    }

    #[test]
    fn cdf_rises_to_one_at_the_max() {
        let mut h = LatencyHistogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let cdf = h.cdf();
        assert!(cdf.len() > 10 && cdf.len() < 400, "{} points", cdf.len());
        assert!(
            cdf.windows(2)
                .all(|w| w[0][0] <= w[1][0] && w[0][1] <= w[1][1])
        );
        let last = cdf.last().copied().unwrap_or_default();
        assert!(
            (last[1] - 1.0).abs() < 1e-12 && (last[0] - 1000.0).abs() < 1.0,
            "{last:?}"
        );
        // Half the samples lie at or below 500 us, within the bucket width.
        let half = cdf
            .iter()
            .find(|p| p[1] >= 0.5)
            .copied()
            .unwrap_or_default();
        assert!((half[0] - 500.0).abs() < 30.0, "{half:?}");
        assert!(LatencyHistogram::new().cdf().is_empty());
    }

    #[test]
    fn long_samples_saturate_but_keep_the_exact_max() {
        let mut h = LatencyHistogram::new();
        h.record(Duration::from_secs(120));
        let p = h.percentiles();
        assert!((p.max - 120e6).abs() < 1e-3, "{p:?}");
        assert!(p.p99 <= p.max);
        assert_eq!(
            LatencyHistogram::new().percentiles(),
            Percentiles::default()
        );
    }
}
