//! Seeds: the one SplitMix64 mixer of the workspace and the episode seeds derived with it.
//!
//! Every derived seed in pherl (episode seeds here, the per-episode sub-streams of the
//! scenarios in `pherl-env`) combines its inputs into one `u64` and passes it through
//! [`splitmix64`], the output function of Steele, Lea & Flood's SplitMix64 (the mixer
//! of `java.util.SplittableRandom`). Changing it changes every seed, so every result:
//! do not.

/// The SplitMix64 finalizer: a bijective mix of `z` whose output bits each depend on
/// every input bit.
#[inline]
pub fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed of episode `episode` of copy `index` under `base_seed` (SplitMix64 mixing).
///
/// Depends on these three numbers only, so a vectorised run gives the same episodes
/// whatever its thread count.
pub fn episode_seed(base_seed: u64, index: usize, episode: u64) -> u64 {
    splitmix64(
        base_seed
            ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ episode.wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // SplitMix64 from state 0: the state advances by the golden gamma and each output
        // is the finalizer of the new state. Reference outputs of the C implementation
        // (Vigna, splitmix64.c) seeded with 0.
        let mut state = 0u64;
        let mut next = || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            splitmix64(state)
        };
        assert_eq!(next(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(next(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(next(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn episode_seeds_are_pinned() {
        // Pinned so that a change of the mixing (which would change every result) fails here.
        assert_eq!(episode_seed(42, 3, 5), 0x1BA2_9B16_DA98_7BA4);
        assert_ne!(episode_seed(1, 0, 0), episode_seed(1, 1, 0));
        assert_ne!(episode_seed(1, 0, 0), episode_seed(1, 0, 1));
    }
}
