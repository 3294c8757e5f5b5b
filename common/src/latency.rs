//! Per-sample latency histograms (HdrHistogram) and their `.hgrm` percentile files.

use std::io::Write;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Percentiles of one histogram, ns.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Percentiles {
    /// Values recorded.
    pub count: u64,
    #[serde(with = "crate::float")]
    /// Mean, ns.
    pub mean: f64,
    /// Median, ns.
    pub p50: u64,
    /// 90th percentile, ns.
    pub p90: u64,
    /// 99th percentile, ns.
    pub p99: u64,
    /// 99.9th percentile, ns.
    pub p999: u64,
    /// 99.99th percentile, ns.
    pub p9999: u64,
    /// Largest value, ns.
    pub max: u64,
    /// Smallest value, ns (absent from report.json files written before it was carried).
    #[serde(default)]
    pub min: u64,
}

/// A latency histogram from 1 ns to 60 s at 3 significant digits; recording never allocates.
#[derive(Debug, Clone)]
pub struct Latency {
    histogram: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// An empty histogram (1 ns to 10 s, 3 significant digits).
    pub fn new() -> Self {
        Self {
            histogram: Histogram::new_with_bounds(1, 60_000_000_000, 3)
                .expect("static bounds are valid"),
        }
    }

    /// Records one value (clamped into range).
    pub fn record(&mut self, ns: u64) {
        self.histogram.saturating_record(ns.max(1));
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.histogram.len()
    }

    /// The percentiles the reports print.
    pub fn percentiles(&self) -> Percentiles {
        let h = &self.histogram;
        if h.is_empty() {
            return Percentiles::default();
        }
        Percentiles {
            count: h.len(),
            mean: h.mean(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
            min: h.min(),
        }
    }

    /// The HDR histogram itself.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.histogram
    }

    /// Writes the HdrHistogram percentile distribution (`.hgrm`, values in µs), the format
    /// HdrHistogram's plotters and `HistogramLogProcessor` read, with the run id in a footer
    /// line (`#[RunId = ...]`).
    pub fn write_hgrm_to(&self, out: &mut impl Write, run_id: &str) -> std::io::Result<()> {
        let h = &self.histogram;
        writeln!(
            out,
            "{:>12} {:>14} {:>10} {:>14}\n",
            "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
        )?;
        if !h.is_empty() {
            for v in h.iter_quantiles(5) {
                let q = v.quantile_iterated_to();
                let inverse = if q < 1.0 {
                    format!("{:>14.2}", 1.0 / (1.0 - q))
                } else {
                    String::new()
                };
                writeln!(
                    out,
                    "{:>12.3} {:>2.12} {:>10} {}",
                    v.value_iterated_to() as f64 / 1000.0,
                    q,
                    v.count_since_last_iteration(),
                    inverse
                )?;
            }
        }
        writeln!(
            out,
            "#[Mean    = {:>12.3}, StdDeviation   = {:>12.3}]",
            h.mean() / 1000.0,
            h.stdev() / 1000.0
        )?;
        writeln!(
            out,
            "#[Max     = {:>12.3}, Total count    = {:>12}]",
            h.max() as f64 / 1000.0,
            h.len()
        )?;
        writeln!(
            out,
            "#[Buckets = {:>12}, SubBuckets     = {:>12}]",
            h.buckets(),
            h.distinct_values()
        )?;
        writeln!(out, "#[RunId   = {run_id}]")?;
        out.flush()
    }
}
