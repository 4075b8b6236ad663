//! Seed derivation: one `u64` per scene, independent streams for everything random in it.
//!
//! Each random process (pile attempt, shelf contents, task `i`) gets its own ChaCha8 generator
//! seeded with `splitmix64(scene_seed ^ stream ^ splitmix64(index))`, so adding a consumer to
//! one stream never shifts the numbers another stream sees.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// The independent random streams of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Pile generation, indexed by attempt.
    Pile = 0x5049_4c45,
    /// Objects already on the shelf.
    Shelf = 0x5348_454c,
    /// Task generation, indexed by task.
    Task = 0x5441_534b,
    /// Executing a task: grasp sampling, IK restarts, RRT, planner choices; indexed by
    /// `task_index << 32 | episode_seed`.
    Episode = 0x4550_4953,
    /// Labelling a scene's candidates for training data, indexed by task.
    Label = 0x4c41_4245,
    /// What the realistic world draws for an episode and the robot does not know: the camera's
    /// noise and calibration, the physics; indexed as [`Stream::Episode`].
    World = 0x574f_524c,
}

/// SplitMix64 finaliser: a bijective mix of a 64-bit value.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of stream `stream`, item `index`, of the scene with seed `seed`.
pub fn derive_seed(seed: u64, stream: Stream, index: u64) -> u64 {
    splitmix64(seed ^ stream as u64 ^ splitmix64(index))
}

/// A generator for stream `stream`, item `index`, of scene `seed`.
pub fn rng_for(seed: u64, stream: Stream, index: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive_seed(seed, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_and_indices_differ() {
        let a = derive_seed(7, Stream::Pile, 0);
        assert_ne!(a, derive_seed(7, Stream::Pile, 1));
        assert_ne!(a, derive_seed(7, Stream::Task, 0));
        assert_ne!(a, derive_seed(8, Stream::Pile, 0));
        assert_eq!(a, derive_seed(7, Stream::Pile, 0));
    }
}

/// What a range of scene seeds is for. Training data comes from the first range; every
/// tuning run, sweep and decision uses validation seeds; reported results use the test range,
/// which no decision may see; seeds from 5,000,000 are kept for outside checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// Below 100,000: training data (the committed models saw part of it).
    Training,
    /// 100,000 to 899,999: tuning and decisions.
    Validation,
    /// 900,000 to 4,999,999: reported results only.
    Test,
    /// 5,000,000 and above: outside checks; none of ours.
    Reserved,
}

impl Split {
    /// The first validation seed.
    pub const VALIDATION_FROM: u64 = 100_000;
    /// The first test seed.
    pub const TEST_FROM: u64 = 900_000;
    /// The first reserved seed.
    pub const RESERVED_FROM: u64 = 5_000_000;

    /// The split scene seed `seed` belongs to.
    pub fn of(seed: u64) -> Split {
        match seed {
            s if s < Self::VALIDATION_FROM => Split::Training,
            s if s < Self::TEST_FROM => Split::Validation,
            s if s < Self::RESERVED_FROM => Split::Test,
            _ => Split::Reserved,
        }
    }

    /// The split's name as tables print it.
    pub fn name(self) -> &'static str {
        match self {
            Split::Training => "training",
            Split::Validation => "validation",
            Split::Test => "test",
            Split::Reserved => "reserved",
        }
    }
}

#[cfg(test)]
mod split_tests {
    use super::Split;

    #[test]
    fn the_ranges_meet_without_gaps() {
        assert_eq!(Split::of(0), Split::Training);
        assert_eq!(Split::of(99_999), Split::Training);
        assert_eq!(Split::of(100_000), Split::Validation);
        assert_eq!(Split::of(899_999), Split::Validation);
        assert_eq!(Split::of(900_000), Split::Test);
        assert_eq!(Split::of(4_999_999), Split::Test);
        assert_eq!(Split::of(5_000_000), Split::Reserved);
    }
}
