//! The pheromone reward term of PERL (§4.2.4, Algorithm 1 line 8): `exp(-β · MAD)` of the
//! values an agent perceives, highest (+1) when they are perfectly equal.

/// Mean absolute deviation from the mean, eq. 6.3: `(1/n) Σ |x_i - x̄|`; 0 for an empty slice.
///
/// NaN inputs give NaN.
pub fn mad(xs: &[f32]) -> f32 {
    if xs.is_empty() {
        return 0.0;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    (xs.iter().map(|&x| (f64::from(x) - mean).abs()).sum::<f64>() / n) as f32
}

/// The MAD reward of §4.2.4: `exp(-beta · MAD(perceived))` (the thesis uses `beta = 1`).
///
/// In `(0, 1]` for `beta >= 0`; exactly 1 when all perceived values are equal.
pub fn mad_reward(perceived: &[f32], beta: f32) -> f32 {
    (-beta * mad(perceived)).exp()
}

/// The MAD reward of §4.2.4 for a fixed number of values, accumulated in `f32`: the step
/// loop's version of [`mad_reward`] (which accumulates in `f64`; the two agree to about
/// 1e-7). `exp(-beta · MAD)` with MAD = `(1/N) Σ |x_i − x̄|` (eq. 6.3).
#[inline]
pub fn mad_reward_fixed<const N: usize>(perceived: &[f32; N], beta: f32) -> f32 {
    let inv = 1.0 / N as f32;
    let mean = perceived.iter().sum::<f32>() * inv;
    let mad = perceived.iter().map(|&x| (x - mean).abs()).sum::<f32>() * inv;
    (-beta * mad).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mad_by_hand() {
        // [0.2, -0.4, 0.6]: mean = 0.4/3 = 0.13333..
        // |dev| = 0.06667 + 0.53333 + 0.46667 = 1.06667 -> / 3 = 0.35556 (= 3.2/9)
        assert!((mad(&[0.2, -0.4, 0.6]) - 3.2 / 9.0).abs() < 1e-6);
        // [1, -1]: mean 0, MAD 1.
        assert_eq!(mad(&[1.0, -1.0]), 1.0);
        assert_eq!(mad(&[]), 0.0);
        assert_eq!(mad(&[0.7]), 0.0);
    }

    #[test]
    fn reward_by_hand() {
        // All equal -> MAD 0 -> reward exactly 1.
        assert_eq!(mad_reward(&[0.3, 0.3, 0.3], 1.0), 1.0);
        // [1, -1]: MAD 1 -> e^-1 = 0.3678794.
        assert!((mad_reward(&[1.0, -1.0], 1.0) - 0.367_879_4).abs() < 1e-6);
        // [0, 0, 1, 1]: mean .5, MAD .5; beta 2 -> e^-1.
        assert!((mad_reward(&[0.0, 0.0, 1.0, 1.0], 2.0) - 0.367_879_4).abs() < 1e-6);
        // beta 0 ignores the pheromones.
        assert_eq!(mad_reward(&[1.0, -1.0], 0.0), 1.0);
    }

    #[test]
    fn fixed_size_reward_by_hand() {
        // As reward_by_hand, for arrays.
        assert_eq!(mad_reward_fixed(&[0.3, 0.3, 0.3], 1.0), 1.0);
        assert!((mad_reward_fixed(&[1.0, -1.0], 1.0) - 0.367_879_4).abs() < 1e-6);
        assert!((mad_reward_fixed(&[0.0, 0.0, 1.0, 1.0], 2.0) - 0.367_879_4).abs() < 1e-6);
        // [0, 0.3, 0.6]: mean 0.3, MAD 0.2 -> e^-0.2 = 0.8187308.
        assert!((mad_reward_fixed(&[0.0, 0.3, 0.6], 1.0) - 0.818_730_8).abs() < 1e-6);
        assert_eq!(mad_reward_fixed(&[1.0, -1.0, 0.5], 0.0), 1.0);
    }
}
