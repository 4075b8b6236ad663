//! Success over tasks with its uncertainty: a percentile bootstrap interval of a success rate
//! (the tasks resampled with replacement) and, for two planners on the same tasks, the paired
//! difference with its bootstrap interval and McNemar's exact test on the tasks where they
//! disagree.
//!
//! Resampling tasks, not episodes: a task's seeds share its scene, so episodes of one task are
//! not independent draws. The bootstrap's random stream is fixed ([`BOOTSTRAP_SEED`]), so a
//! table is reproducible from its rows.
//!
//! ```
//! use profile::{bootstrap_rate, mcnemar_exact, paired, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};
//!
//! // Nine of ten tasks solved: the interval holds 90% and stays within [0, 100].
//! let solved = [true, true, true, true, true, true, true, true, true, false];
//! let (low, high) = bootstrap_rate(&solved, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED).unwrap();
//! assert!(low < 90.0 && 90.0 <= high && high <= 100.0);
//! // Five tasks only b solved, none only a: p = 2 / 2^5.
//! assert!((mcnemar_exact(0, 5) - 0.0625).abs() < 1e-12);
//! let other = [true; 10];
//! let d = paired(&solved, &other, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED).unwrap();
//! assert_eq!((d.a_only, d.b_only, d.diff_pct), (0, 1, 10.0));
//! ```

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Resamples per interval: enough for the 2.5% and 97.5% percentiles to settle to a tenth of
/// a percent on a hundred tasks.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;
/// The seed of every bootstrap's stream.
pub const BOOTSTRAP_SEED: u64 = 0x5eed;

/// The 95% percentile bootstrap interval of the success rate of `solved`, in percent (None for
/// no tasks).
pub fn bootstrap_rate(solved: &[bool], resamples: usize, seed: u64) -> Option<(f64, f64)> {
    let rates = resample(solved.len(), resamples, seed, |pick| {
        100.0 * pick.iter().filter(|&&i| solved[i]).count() as f64 / solved.len() as f64
    })?;
    Some(interval(rates))
}

/// Two planners on the same tasks (`a[i]`, `b[i]`: task `i` solved).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Paired {
    /// Tasks compared.
    pub tasks: usize,
    /// Tasks only `a` solved.
    pub a_only: usize,
    /// Tasks only `b` solved.
    pub b_only: usize,
    /// `b`'s success rate less `a`'s, percentage points.
    pub diff_pct: f64,
    /// Its 95% paired bootstrap interval (the same resampled tasks for both).
    pub ci95: (f64, f64),
    /// McNemar's exact two-sided p on the discordant tasks.
    pub p: f64,
}

/// [`Paired`] for `a` against `b`; None when the lengths differ or there are no tasks.
pub fn paired(a: &[bool], b: &[bool], resamples: usize, seed: u64) -> Option<Paired> {
    if a.len() != b.len() {
        return None;
    }
    let n = a.len();
    let diff = |pick: &[usize]| {
        let d: i64 = pick.iter().map(|&i| i64::from(b[i]) - i64::from(a[i])).sum();
        100.0 * d as f64 / n as f64
    };
    let all: Vec<usize> = (0..n).collect();
    let diff_pct = (n > 0).then(|| diff(&all))?;
    let ci95 = interval(resample(n, resamples, seed, diff)?);
    let a_only = (0..n).filter(|&i| a[i] && !b[i]).count();
    let b_only = (0..n).filter(|&i| b[i] && !a[i]).count();
    Some(Paired { tasks: n, a_only, b_only, diff_pct, ci95, p: mcnemar_exact(a_only, b_only) })
}

/// McNemar's exact test: under "neither planner is better" each discordant task is a fair
/// coin, so p = 2 P(X <= min) for X ~ Binomial(a_only + b_only, 1/2), at most 1.
pub fn mcnemar_exact(a_only: usize, b_only: usize) -> f64 {
    let n = a_only + b_only;
    if n == 0 {
        return 1.0;
    }
    let k = a_only.min(b_only);
    // ln C(n, j) - n ln 2, summed term by term: exact enough for n in the thousands.
    let ln2n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0;
    let mut tail = 0.0;
    for j in 0..=k {
        if j > 0 {
            ln_c += ((n - j + 1) as f64).ln() - (j as f64).ln();
        }
        tail += (ln_c - ln2n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// `stat` of `resamples` draws of `n` task indices with replacement (None for no tasks).
fn resample(n: usize, resamples: usize, seed: u64, stat: impl Fn(&[usize]) -> f64) -> Option<Vec<f64>> {
    if n == 0 || resamples == 0 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pick = vec![0; n];
    let mut out = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        for p in &mut pick {
            *p = rng.random_range(0..n);
        }
        out.push(stat(&pick));
    }
    Some(out)
}

/// The 2.5% and 97.5% percentiles of `values`.
fn interval(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((q * values.len() as f64) as usize).min(values.len() - 1)];
    (at(0.025), at(0.975))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_binomial_tail_by_hand() {
        // 1 against 9 discordant: 2 (C(10,0) + C(10,1)) / 2^10 = 22 / 1024.
        assert!((mcnemar_exact(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-12, "symmetric");
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(3, 3), 1.0, "capped at 1");
        // 0 against 20: 2 / 2^20.
        assert!((mcnemar_exact(0, 20) - 2.0 / 1_048_576.0).abs() < 1e-15);
    }

    #[test]
    fn mcnemar_of_the_published_worked_example() {
        // Fagerland, Lydersen and Laake (2013), "The McNemar test for binary matched-pairs data:
        // mid-p and asymptotic are better than exact conditional", BMC Medical Research
        // Methodology 13:91, the airway hyper-responsiveness example: 1 and 7 discordant pairs
        // of 21, the exact conditional p given as 0.070 (2 x 9 / 256 = 0.0703).
        assert!((mcnemar_exact(1, 7) - 0.070).abs() < 5e-4, "{}", mcnemar_exact(1, 7));
        assert!((mcnemar_exact(7, 1) - 18.0 / 256.0).abs() < 1e-12);
    }

    #[test]
    fn bootstrap_intervals_hold_the_rate_and_are_reproducible() {
        let solved: Vec<bool> = (0..120).map(|i| i % 10 != 0).collect();
        let a = bootstrap_rate(&solved, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED).unwrap();
        assert_eq!(a, bootstrap_rate(&solved, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED).unwrap());
        assert!(a.0 < 90.0 && 90.0 < a.1, "{a:?}");
        // About +-1.96 sqrt(p (1 - p) / n) = +-5.4 points.
        assert!((a.1 - a.0 - 10.7).abs() < 2.0, "{a:?}");
        assert_eq!(bootstrap_rate(&[true; 7], 100, 1), Some((100.0, 100.0)));
        assert_eq!(bootstrap_rate(&[], 100, 1), None);
    }

    #[test]
    fn paired_differences_count_the_discordant_tasks() {
        let a = [true, true, false, false, true, false];
        let b = [true, false, true, true, true, true];
        let d = paired(&a, &b, 500, 3).unwrap();
        assert_eq!((d.tasks, d.a_only, d.b_only), (6, 1, 3));
        assert!((d.diff_pct - 100.0 * 2.0 / 6.0).abs() < 1e-9);
        assert!(d.ci95.0 <= d.diff_pct && d.diff_pct <= d.ci95.1);
        assert!((d.p - mcnemar_exact(1, 3)).abs() < 1e-12);
        assert_eq!(paired(&a, &b[..5], 500, 3), None);
    }
}
