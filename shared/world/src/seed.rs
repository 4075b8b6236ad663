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
