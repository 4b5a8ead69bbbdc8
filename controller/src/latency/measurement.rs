//! One measurement: its percentiles (what the table and the JSON give) and its distribution
//! (what the plot draws).

use common::reports::SpinWindowCounts;
use common::runtime::{LatencyHistogram, Percentiles};
use serde::{Deserialize, Serialize};

/// Percentiles of one measurement, in microseconds, and its distribution.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Median, us.
    pub p50_us: f64,
    /// 90th percentile, us.
    pub p90_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// 99.9th percentile, us.
    pub p999_us: f64,
    /// Largest sample, us.
    pub max_us: f64,
    /// Samples.
    pub samples: u64,
    /// Realtime runs: ticks that went without a fresh command (held the last torque).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_commands: Option<u64>,
    /// Realtime runs: ticks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u64>,
    /// Realtime runs with the controller's spin-ahead: the samples it met in its busy-poll
    /// window and by the event.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin_window: Option<SpinWindowCounts>,
    /// `[us, fraction at or below]` (not in the JSON: the plot's data).
    #[serde(skip)]
    pub cdf: Vec<[f64; 2]>,
}

impl Measurement {
    /// From percentiles and a distribution (as the plant reports them).
    pub fn from_percentiles(p: &Percentiles, cdf: Vec<[f64; 2]>) -> Self {
        Self {
            p50_us: p.p50,
            p90_us: p.p90,
            p99_us: p.p99,
            p999_us: p.p999,
            max_us: p.max,
            samples: p.count,
            late_commands: None,
            ticks: None,
            spin_window: None,
            cdf,
        }
    }

    /// From a histogram recorded here.
    pub fn from_histogram(h: &LatencyHistogram) -> Self {
        Self::from_percentiles(&h.percentiles(), h.cdf())
    }
}
