//! Latency distributions: count, mean, nearest-rank percentiles and extremes, in ms.

/// The distribution of a set of latencies, ms. Percentiles are nearest-rank (the smallest value
/// with at least p% of the values at or below it), as `reorient launch` reports them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distribution {
    /// How many values.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// Median (nearest rank).
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest value.
    pub max: f64,
}

impl Distribution {
    /// The distribution of the finite values among `values`; None if there are none.
    ///
    /// ```
    /// let d = profile::Distribution::of(&[4.0, 1.0, 3.0, 2.0, f64::NAN]).unwrap();
    /// assert_eq!((d.n, d.mean, d.min, d.p50, d.p90, d.max), (4, 2.5, 1.0, 2.0, 4.0, 4.0));
    /// ```
    pub fn of(values: &[f64]) -> Option<Distribution> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let (&min, &max) = (sorted.first()?, sorted.last()?);
        let at = |p| percentile(&sorted, p).unwrap_or(max);
        Some(Distribution {
            n: sorted.len(),
            mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
            min,
            p50: at(50.0),
            p90: at(90.0),
            p99: at(99.0),
            max,
        })
    }
}

/// Nearest-rank percentile `p` (0..=100) of ascending `sorted`; None when it is empty.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (p / 100.0 * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

/// The median of `values` (nearest rank); None when there are none.
pub(crate) fn median(values: &[f64]) -> Option<f64> {
    Distribution::of(values).map(|d| d.p50)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        // Table: values 1..=10; p -> the smallest value with at least p% at or below it.
        let sorted: Vec<f64> = (1..=10).map(f64::from).collect();
        for (p, want) in
            [(0.0, 1.0), (10.0, 1.0), (11.0, 2.0), (50.0, 5.0), (90.0, 9.0), (99.0, 10.0), (100.0, 10.0)]
        {
            assert_eq!(percentile(&sorted, p), Some(want), "p{p}");
        }
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(Distribution::of(&[f64::NAN]), None);
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
    }
}
