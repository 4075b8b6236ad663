//! ReorientBot's two-stage selection of reorientation poses (Wada et al., ICRA 2022; its
//! `reorient_dynamic.py`), as pure functions of the networks' scores:
//! 1. [`stage1`]: each candidate's pickable score averaged over the place grasps (in the
//!    network's graph, `models::reorientbot::Pickable::mean_score`); the threshold
//!    lowered from 0.9 to 0.1 over ten steps ([`THRESHOLDS`]) until more than
//!    [`STAGE1_MIN_PASSING`] candidates pass (else those passing the last); at most
//!    [`STAGE1_KEEP`] of them drawn at random, without replacement.
//! 2. [`stage2`]: every pick grasp x those candidates scored by the product of graspable,
//!    placable and reorientable; the best [`TOP_PER_GRASP`] candidates of each grasp kept, all
//!    sorted by that product, best first. Motion planning tries them in that order.

use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;

/// Stage 1's thresholds in the order tried: `linspace(0.9, 0.1, 10)`.
pub const THRESHOLDS: [f32; 10] = {
    let mut t = [0.0; 10];
    let mut i = 0;
    while i < 10 {
        t[i] = 0.9 - 0.8 * i as f32 / 9.0;
        i += 1;
    }
    t
};
/// Stage 1 stops lowering its threshold once more than this many candidates pass.
pub const STAGE1_MIN_PASSING: usize = 100;
/// Stage 1 keeps at most this many of the passing candidates, drawn at random.
pub const STAGE1_KEEP: usize = 1000;
/// Stage 2 keeps this many candidates per pick grasp.
pub const TOP_PER_GRASP: usize = 3;

/// The threshold stage 1 settles on for `mean` scores: the first of [`THRESHOLDS`] that more
/// than [`STAGE1_MIN_PASSING`] candidates pass, else the last.
pub fn stage1_threshold(mean: &[f32]) -> f32 {
    let last = THRESHOLDS[THRESHOLDS.len() - 1];
    THRESHOLDS
        .into_iter()
        .find(|&t| mean.iter().filter(|&&s| s > t).count() > STAGE1_MIN_PASSING)
        .unwrap_or(last)
}

/// Stage 1: indices of the candidates kept, at most [`STAGE1_KEEP`] of those above
/// [`stage1_threshold`], drawn from `rng` without replacement (in the order drawn).
pub fn stage1(mean: &[f32], rng: &mut ChaCha8Rng) -> Vec<usize> {
    let threshold = stage1_threshold(mean);
    let passing: Vec<usize> = (0..mean.len()).filter(|&i| mean[i] > threshold).collect();
    if passing.len() <= STAGE1_KEEP {
        return passing;
    }
    sample(rng, passing.len(), STAGE1_KEEP).into_iter().map(|k| passing[k]).collect()
}

/// One pair stage 2 ranks: a pick grasp and a candidate (indices), with its score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    pub grasp: usize,
    pub candidate: usize,
    /// Graspable x placable x reorientable.
    pub score: f32,
}

/// Stage 2: `products` holds `grasps` rows of `candidates` products (grasp-major); the best
/// [`TOP_PER_GRASP`] candidates of each grasp, all sorted by product, best first (ties: the
/// lower grasp, then the lower candidate, first).
pub fn stage2(products: &[f32], grasps: usize, candidates: usize) -> Vec<Pair> {
    let mut pairs = Vec::with_capacity(grasps * TOP_PER_GRASP);
    for g in 0..grasps {
        let row = &products[g * candidates..(g + 1) * candidates];
        let mut order: Vec<usize> = (0..candidates).collect();
        order.sort_by(|&a, &b| row[b].total_cmp(&row[a]).then(a.cmp(&b)));
        pairs.extend(order.into_iter().take(TOP_PER_GRASP).map(|c| Pair {
            grasp: g,
            candidate: c,
            score: row[c],
        }));
    }
    pairs.sort_by(|a, b| {
        b.score.total_cmp(&a.score).then(a.grasp.cmp(&b.grasp)).then(a.candidate.cmp(&b.candidate))
    });
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn thresholds_fall_from_0_9_to_0_1_in_ten_steps() {
        assert!((THRESHOLDS[0] - 0.9).abs() < 1e-6 && (THRESHOLDS[9] - 0.1).abs() < 1e-6);
        for w in THRESHOLDS.windows(2) {
            assert!((w[0] - w[1] - 0.8 / 9.0).abs() < 1e-6);
        }
    }

    #[test]
    fn stage1_lowers_its_threshold_until_more_than_100_pass() {
        // 50 candidates at 0.95, 60 at 0.75, 500 at 0.5, 1000 at 0.05.
        let mut mean = vec![0.95; 50];
        mean.extend([0.75; 60]);
        mean.extend([0.5; 500]);
        mean.extend([0.05; 1000]);
        // 0.9 passes 50, 0.811 passes 50, 0.722 passes 110 > 100.
        assert!((stage1_threshold(&mean) - THRESHOLDS[2]).abs() < 1e-6);
        let kept = stage1(&mean, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(kept, (0..110).collect::<Vec<_>>());
        // None passes more than 100: the last threshold, whatever passes it.
        let few = [0.95, 0.5, 0.2, 0.05];
        assert!((stage1_threshold(&few) - 0.1).abs() < 1e-6);
        assert_eq!(stage1(&few, &mut ChaCha8Rng::seed_from_u64(1)), vec![0, 1, 2]);
    }

    #[test]
    fn stage1_draws_at_most_1000_distinct_passing_candidates_reproducibly() {
        let mean: Vec<f32> = (0..5000).map(|i| if i % 2 == 0 { 0.95 } else { 0.0 }).collect();
        let a = stage1(&mean, &mut ChaCha8Rng::seed_from_u64(7));
        let b = stage1(&mean, &mut ChaCha8Rng::seed_from_u64(7));
        let c = stage1(&mean, &mut ChaCha8Rng::seed_from_u64(8));
        assert_eq!(a.len(), STAGE1_KEEP);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|&i| i % 2 == 0));
        let mut distinct = a.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), STAGE1_KEEP);
    }

    #[test]
    fn stage2_keeps_three_per_grasp_sorted_by_product() {
        // 2 grasps x 5 candidates.
        let products = [
            0.9, 0.1, 0.8, 0.7, 0.6, // grasp 0: candidates 0, 2, 3
            0.2, 0.95, 0.3, 0.05, 0.85, // grasp 1: candidates 1, 4, 2
        ];
        let pairs = stage2(&products, 2, 5);
        let got: Vec<(usize, usize)> = pairs.iter().map(|p| (p.grasp, p.candidate)).collect();
        assert_eq!(got, vec![(1, 1), (0, 0), (1, 4), (0, 2), (0, 3), (1, 2)]);
        assert!(pairs.windows(2).all(|w| w[0].score >= w[1].score));
        // Fewer candidates than three: all of them.
        assert_eq!(stage2(&[0.5, 0.4], 1, 2).len(), 2);
    }
}
