//! Whether two samples differ beyond noise, with no assumption of normality: the Mann-Whitney
//! U test (normal approximation, tie-corrected variance, continuity correction, two-sided p),
//! two effect sizes (Cliff's delta and the Hodges-Lehmann shift), and Wilson's score interval
//! for a success rate.
//!
//! Throughout, `a` is the baseline and `b` the sample judged against it: a positive `z`,
//! delta or shift means `b` tends to be larger (for latencies: slower).
//!
//! ```
//! use profile::{hodges_lehmann, mann_whitney, wilson, Z_95};
//!
//! let a = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0];
//! let b = [20.0, 21.0, 22.0, 23.0, 24.0, 25.0];
//! let t = mann_whitney(&a, &b).unwrap();
//! // Every b is above every a: U_a = 0, U_b = 36, delta = 1.
//! assert_eq!((t.u_a, t.u_b, t.delta), (0.0, 36.0, 1.0));
//! assert!(t.p < 0.01);
//! assert_eq!(hodges_lehmann(&a, &b), Some(10.0));
//! let (low, high) = wilson(8, 10, Z_95).unwrap();
//! assert!((low - 0.4902).abs() < 1e-4 && (high - 0.9433).abs() < 1e-4);
//! ```

/// The standard normal quantile of 0.975: a two-sided 95% interval is `estimate +- Z_95 * se`.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Most pairs [`hodges_lehmann`] forms; larger samples are thinned to evenly spaced order
/// statistics first.
pub const MAX_PAIRS: usize = 4_000_000;

/// The Mann-Whitney U test of two independent samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MannWhitney {
    /// Finite values in `a`.
    pub n_a: usize,
    /// Finite values in `b`.
    pub n_b: usize,
    /// Pairs `(x in a, y in b)` with `x > y`, a tie counting one half (`R_a - n_a (n_a + 1) / 2`).
    pub u_a: f64,
    /// Pairs with `y > x`, likewise; `u_a + u_b = n_a n_b`.
    pub u_b: f64,
    /// `(u_b - n_a n_b / 2)`, moved half a unit towards 0 (continuity), over U's standard
    /// deviation with the tie correction; 0 when every value is tied.
    pub z: f64,
    /// Two-sided p value from the normal approximation: `P(|Z| >= |z|)`.
    pub p: f64,
    /// Cliff's delta, `P(y > x) - P(y < x)` over all pairs: -1..=1, 0 for no tendency.
    pub delta: f64,
}

/// The Mann-Whitney U test of `b` against `a` over their finite values; None when either has
/// none.
///
/// Ranks are midranks over the pooled sample; U's variance is
/// `n_a n_b / 12 * ((N + 1) - sum(t^3 - t) / (N (N - 1)))` with `t` the size of each group of
/// tied values, as in R's `wilcox.test(correct = TRUE, exact = FALSE)` and SciPy's
/// `mannwhitneyu(method = "asymptotic")`.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> Option<MannWhitney> {
    let finite = |v: &[f64]| v.iter().copied().filter(|x| x.is_finite()).collect::<Vec<f64>>();
    let (a, b) = (finite(a), finite(b));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (n_a, n_b) = (a.len(), b.len());
    // Pool the samples, remembering which each value came from, and sort.
    let mut pooled: Vec<(f64, bool)> =
        a.iter().map(|&x| (x, false)).chain(b.iter().map(|&y| (y, true))).collect();
    pooled.sort_by(|p, q| p.0.total_cmp(&q.0));
    let n = pooled.len();
    let (mut rank_sum_a, mut ties) = (0.0, 0.0);
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && pooled[j].0 == pooled[i].0 {
            j += 1;
        }
        // Positions i..j (0-based) share the midrank of ranks i + 1 ..= j.
        let midrank = (i + 1 + j) as f64 / 2.0;
        let from_a = pooled[i..j].iter().filter(|(_, in_b)| !in_b).count();
        rank_sum_a += midrank * from_a as f64;
        let t = (j - i) as f64;
        ties += t * t * t - t;
        i = j;
    }
    let (fa, fb, fn_) = (n_a as f64, n_b as f64, n as f64);
    let pairs = fa * fb;
    let u_a = rank_sum_a - fa * (fa + 1.0) / 2.0;
    let u_b = pairs - u_a;
    let variance = if n > 1 { pairs / 12.0 * ((fn_ + 1.0) - ties / (fn_ * (fn_ - 1.0))) } else { 0.0 };
    let d = u_b - pairs / 2.0;
    let z = if variance > 0.0 { d.signum() * (d.abs() - 0.5).max(0.0) / variance.sqrt() } else { 0.0 };
    Some(MannWhitney { n_a, n_b, u_a, u_b, z, p: two_sided_p(z), delta: (u_b - u_a) / pairs })
}

/// The smallest two-sided p [`mann_whitney`] can give for samples of `n_a` and `n_b` values
/// (fully separated, no ties): at or above a significance level, no difference between such
/// samples can be significant. 1 when either is empty.
pub fn smallest_p(n_a: usize, n_b: usize) -> f64 {
    let (fa, fb) = (n_a as f64, n_b as f64);
    let variance = fa * fb * (fa + fb + 1.0) / 12.0;
    if variance <= 0.0 {
        return 1.0;
    }
    two_sided_p((fa * fb / 2.0 - 0.5).max(0.0) / variance.sqrt())
}

/// `P(|Z| >= |z|)` for a standard normal `Z`.
pub fn two_sided_p(z: f64) -> f64 {
    erfc(z.abs() / std::f64::consts::SQRT_2).min(1.0)
}

/// The complementary error function, relative error below 1.2e-7 everywhere (the Chebyshev
/// fit of Numerical Recipes, `erfcc`).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The Hodges-Lehmann estimate of the shift from `a` to `b`: the median of `y - x` over all
/// pairs `(x in a, y in b)` of finite values (the mean of the middle two for an even count);
/// None when either sample has no finite value. Samples with more than [`MAX_PAIRS`] pairs are
/// each first thinned to evenly spaced order statistics.
pub fn hodges_lehmann(a: &[f64], b: &[f64]) -> Option<f64> {
    let sorted = |v: &[f64]| {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        s
    };
    let (mut a, mut b) = (sorted(a), sorted(b));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    if a.len().saturating_mul(b.len()) > MAX_PAIRS {
        let side = (MAX_PAIRS as f64).sqrt() as usize;
        a = thinned(&a, side);
        b = thinned(&b, side);
    }
    let mut d: Vec<f64> = a.iter().flat_map(|x| b.iter().map(move |y| y - x)).collect();
    d.sort_by(f64::total_cmp);
    let m = d.len();
    Some(if m % 2 == 1 { d[m / 2] } else { (d[m / 2 - 1] + d[m / 2]) / 2.0 })
}

/// At most `k` evenly spaced order statistics of ascending `s`.
fn thinned(s: &[f64], k: usize) -> Vec<f64> {
    if s.len() <= k || k == 0 {
        return s.to_vec();
    }
    (0..k).map(|i| s[(i * (s.len() - 1)) / (k - 1).max(1)]).collect()
}

/// Wilson's score interval for a proportion, `successes` of `n`, at normal quantile `z`
/// ([`Z_95`] for 95%): `(low, high)` within 0..=1. None when `n` is 0 or `successes > n`.
pub fn wilson(successes: usize, n: usize, z: f64) -> Option<(f64, f64)> {
    if n == 0 || successes > n {
        return None;
    }
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(got: f64, want: f64, tol: f64) -> bool {
        (got - want).abs() <= tol
    }

    #[test]
    fn u_by_hand() {
        // a = 1, 3, 5; b = 2, 4, 6, 8. Pairs with x > y: 3 > 2, 5 > 2, 5 > 4: U_a = 3, U_b = 9.
        let t = mann_whitney(&[1.0, 3.0, 5.0], &[2.0, 4.0, 6.0, 8.0]).unwrap();
        assert_eq!((t.n_a, t.n_b, t.u_a, t.u_b), (3, 4, 3.0, 9.0));
        // Mean 6, variance 3 * 4 * 8 / 12 = 8; z = (9 - 6 - 0.5) / sqrt(8) = 0.8839.
        assert!(close(t.z, 2.5 / 8f64.sqrt(), 1e-12), "{t:?}");
        // P(|Z| >= 0.8839) = 0.3768.
        assert!(close(t.p, 0.376_759, 1e-5), "{t:?}");
        assert!(close(t.delta, 6.0 / 12.0, 1e-12));
    }

    #[test]
    fn u_with_ties_by_hand() {
        // a = 1, 2, 2; b = 2, 3. Pooled ranks: 1 -> 1; the three 2s -> 3; 3 -> 5. R_a = 7, so
        // U_a = 7 - 6 = 1 (the tied pairs (2, 2) count one half each: 0.5 + 0.5).
        let t = mann_whitney(&[1.0, 2.0, 2.0], &[2.0, 3.0]).unwrap();
        assert_eq!((t.u_a, t.u_b), (1.0, 5.0));
        // Variance 6 / 12 * (6 - (27 - 3) / 20) = 2.4; z = (5 - 3 - 0.5) / sqrt(2.4).
        let z = 1.5 / 2.4f64.sqrt();
        assert!(close(t.z, z, 1e-12), "{t:?}");
        // Cliff's delta: b above a in 4 pairs, below in 0, tied in 2: (4 - 0) / 6.
        assert!(close(t.delta, 4.0 / 6.0, 1e-12));
    }

    #[test]
    fn u_of_the_textbook_example() {
        // Hollander & Wolfe (1973), p. 69: permeability constants of the human chorioamnion at
        // term (x) and at 12-26 weeks (y); the example of R's wilcox.test, W = U_x = 35.
        let x = [0.80, 0.83, 1.89, 1.04, 1.45, 1.38, 1.91, 1.64, 0.73, 1.46];
        let y = [1.15, 0.88, 0.90, 0.74, 1.21];
        let t = mann_whitney(&y, &x).unwrap();
        assert_eq!((t.u_a, t.u_b), (15.0, 35.0));
        // No ties: mean 25, variance 50 * 16 / 12; z = (35 - 25 - 0.5) / 8.165 = 1.1635, the
        // two-sided p of R's wilcox.test(x, y, exact = FALSE): 0.2446.
        assert!(close(t.z, 9.5 / (50.0f64 * 16.0 / 12.0).sqrt(), 1e-12), "{t:?}");
        assert!(close(t.p, 0.244_6, 1e-4), "{t:?}");
        // The same test the other way round: the same p, the signs flipped.
        let r = mann_whitney(&x, &y).unwrap();
        assert_eq!((r.u_a, r.u_b, r.p), (t.u_b, t.u_a, t.p));
        assert!(close(r.z, -t.z, 1e-12) && close(r.delta, -t.delta, 1e-12));
        assert!(close(t.delta, 0.4, 1e-12));
    }

    #[test]
    fn separated_samples_and_degenerate_ones() {
        // Four against four, fully separated: z = (8 - 0.5) / sqrt(12), p = 0.0304: below
        // 0.05, not below 0.01 (the normal approximation's smallest p at this size).
        let t = mann_whitney(&[1.0, 2.0, 3.0, 4.0], &[5.0, 6.0, 7.0, 8.0]).unwrap();
        assert!(close(t.z, 7.5 / 12f64.sqrt(), 1e-12));
        assert!(close(t.p, 0.030_383, 1e-5), "{t:?}");
        assert_eq!(t.delta, 1.0);
        assert!(close(smallest_p(4, 4), t.p, 1e-12));
        assert!(smallest_p(5, 5) > 0.01 && smallest_p(6, 6) < 0.01);
        assert_eq!((smallest_p(0, 3), smallest_p(1, 1)), (1.0, 1.0));
        // Everything tied: no evidence at all.
        let t = mann_whitney(&[2.0, 2.0], &[2.0, 2.0, 2.0]).unwrap();
        assert_eq!((t.z, t.p, t.delta), (0.0, 1.0, 0.0));
        // Identical samples: z is 0 after the continuity correction.
        let t = mann_whitney(&[1.0, 5.0, 9.0], &[1.0, 5.0, 9.0]).unwrap();
        assert_eq!((t.z, t.p), (0.0, 1.0));
        // One value each, and nothing finite.
        assert_eq!(mann_whitney(&[1.0], &[2.0]).map(|t| t.p), Some(1.0));
        assert_eq!(mann_whitney(&[f64::NAN], &[1.0]), None);
        assert_eq!(mann_whitney(&[], &[1.0]), None);
    }

    #[test]
    fn normal_tail_probabilities() {
        for (z, p) in
            [(0.0, 1.0), (1.0, 0.317_310_5), (1.959_964, 0.05), (2.575_829, 0.01), (3.290_527, 0.001)]
        {
            assert!(close(two_sided_p(z), p, 1e-5 * p), "z {z}: {}", two_sided_p(z));
            assert_eq!(two_sided_p(-z), two_sided_p(z));
        }
    }

    #[test]
    fn hodges_lehmann_by_hand() {
        // b - a over the 9 pairs: 1, 0, -1, 3, 2, 1, 8, 7, 6 -> sorted, the fifth is 2.
        assert_eq!(hodges_lehmann(&[1.0, 2.0, 3.0], &[2.0, 4.0, 9.0]), Some(2.0));
        // An even count: 2 - 1, 2 - 3, 5 - 1, 5 - 3 = -1, 1, 2, 4 -> (1 + 2) / 2.
        assert_eq!(hodges_lehmann(&[1.0, 3.0], &[2.0, 5.0]), Some(1.5));
        assert_eq!(hodges_lehmann(&[1.0, f64::NAN], &[4.0]), Some(3.0));
        assert_eq!(hodges_lehmann(&[], &[4.0]), None);
        // A constant shift is recovered exactly, also past the pair limit.
        let a: Vec<f64> = (0..3000).map(|i| (i * 7 % 3000) as f64).collect();
        let b: Vec<f64> = a.iter().map(|x| x + 200.0).collect();
        assert_eq!(hodges_lehmann(&a, &b), Some(200.0));
    }

    #[test]
    fn wilson_intervals_of_the_textbook_table() {
        // Newcombe (1998), Statistics in Medicine 17, table I, method 3 (score, no continuity
        // correction).
        for (k, n, low, high) in [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ] {
            let (l, h) = wilson(k, n, Z_95).unwrap();
            assert!(close(l, low, 5e-5) && close(h, high, 5e-5), "{k}/{n}: {l:.4}-{h:.4}");
        }
        let (l, h) = wilson(10, 10, Z_95).unwrap();
        assert!(close(l, 0.7225, 5e-5) && close(h, 1.0, 1e-12), "{l} {h}");
        assert_eq!(wilson(0, 0, Z_95), None);
        assert_eq!(wilson(3, 2, Z_95), None);
    }
}
