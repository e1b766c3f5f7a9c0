//! Activation functions, with a fast rational `tanh` accurate to a few f32 ulps.

use serde::{Deserialize, Serialize};

/// Element-wise activation of a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// Hyperbolic tangent ([`fast_tanh`]).
    Tanh,
    /// Rectified linear unit.
    Relu,
    /// No activation (linear output).
    Identity,
}

/// `tanh(x)` as a 13/6 rational approximation on `[-7.9, 7.9]` (Eigen's
/// `generic_fast_tanh_float`), clamped to `[-1, 1]`; max abs error 4.3e-7, relative error
/// < 1e-6 below |x| = 1 (tested).
/// Branch-free, so it vectorises; about 4x faster than `f32::tanh`.
#[inline(always)]
#[allow(clippy::excessive_precision)] // Eigen's published coefficients, kept verbatim
pub fn fast_tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A1: f32 = 4.893_524_6e-3;
    const A3: f32 = 6.372_619_3e-4;
    const A5: f32 = 1.485_722_4e-5;
    const A7: f32 = 5.122_297e-8;
    const A9: f32 = -8.604_672e-11;
    const A11: f32 = 2.000_188e-13;
    const A13: f32 = -2.760_768_5e-16;
    const B0: f32 = 4.893_525_2e-3;
    const B2: f32 = 2.268_434_6e-3;
    const B4: f32 = 1.185_347_1e-4;
    const B6: f32 = 1.198_258_4e-6;
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let mut p = x2 * A13 + A11;
    p = x2 * p + A9;
    p = x2 * p + A7;
    p = x2 * p + A5;
    p = x2 * p + A3;
    p = x2 * p + A1;
    p *= x;
    let mut q = x2 * B6 + B4;
    q = x2 * q + B2;
    q = x2 * q + B0;
    (p / q).clamp(-1.0, 1.0)
}

impl Activation {
    /// Applies the activation in place.
    #[inline]
    pub fn apply(self, xs: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if self == Activation::Tanh && std::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { tanh_avx2(xs) };
                return;
            }
            if self == Activation::Relu && std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                unsafe { relu_avx512(xs) };
                return;
            }
        }
        match self {
            Activation::Tanh => xs.iter_mut().for_each(|x| *x = fast_tanh(*x)),
            Activation::Relu => xs.iter_mut().for_each(|x| *x = x.max(0.0)),
            Activation::Identity => {}
        }
    }

    /// Multiplies `d` (gradient w.r.t. the activation's output `y`) by the derivative,
    /// expressed through the output: `1 - y²` for tanh, `[y > 0]` for ReLU.
    #[inline]
    pub fn backprop(self, y: &[f32], d: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        {
            if self == Activation::Relu && std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                unsafe { relu_backprop_avx512(y, d) };
                return;
            }
        }
        match self {
            Activation::Tanh => d.iter_mut().zip(y).for_each(|(d, &y)| *d *= 1.0 - y * y),
            Activation::Relu => d
                .iter_mut()
                .zip(y)
                .for_each(|(d, &y)| *d = if y > 0.0 { *d } else { 0.0 }),
            Activation::Identity => {}
        }
    }
}

/// The same [`fast_tanh`] loop, vectorised 8-wide (same operations, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tanh_avx2(xs: &mut [f32]) {
    xs.iter_mut().for_each(|x| *x = fast_tanh(*x));
}

/// The ReLU loop, vectorised 16-wide (same operation, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn relu_avx512(xs: &mut [f32]) {
    xs.iter_mut().for_each(|x| *x = x.max(0.0));
}

/// The ReLU derivative mask, vectorised 16-wide (same selection, same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn relu_backprop_avx512(y: &[f32], d: &mut [f32]) {
    d.iter_mut()
        .zip(y)
        .for_each(|(d, &y)| *d = if y > 0.0 { *d } else { 0.0 });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_is_accurate_and_bounded() {
        let mut max_err = 0.0f64;
        let mut x = -12.0f32;
        while x <= 12.0 {
            let y = fast_tanh(x);
            assert!((-1.0..=1.0).contains(&y), "tanh({x}) = {y}");
            max_err = max_err.max((y as f64 - (x as f64).tanh()).abs());
            x += 1.0e-4;
        }
        // Measured 4.3e-7 (near |x| = 5.9, i.e. ~7 ulps of values close to 1);
        // f32::tanh itself is within 1e-7. Ample for training: 1 - y² there is 3e-5.
        assert!(max_err < 5.0e-7, "max abs error {max_err}");
        // Relative accuracy where values are small.
        let mut x = 1.0e-6f32;
        while x < 1.0 {
            let rel = (fast_tanh(x) as f64 / (x as f64).tanh() - 1.0).abs();
            assert!(rel < 1e-6, "relative error {rel} at {x}");
            x *= 1.01;
        }
        assert_eq!(fast_tanh(0.0), 0.0);
        assert_eq!(fast_tanh(-3.0), -fast_tanh(3.0));
        assert_eq!(fast_tanh(100.0), 1.0);
    }

    #[test]
    fn derivatives_through_outputs() {
        let y = [0.5f32, -0.2, 0.0];
        let mut d = [1.0f32; 3];
        Activation::Tanh.backprop(&y, &mut d);
        assert_eq!(d, [0.75, 1.0 - 0.04, 1.0]);
        let mut d = [2.0f32; 3];
        Activation::Relu.backprop(&y, &mut d);
        assert_eq!(d, [2.0, 0.0, 0.0]);
    }

    #[test]
    fn relu_paths_give_the_scalar_loops_bits() {
        // 37 values (two full vectors and a tail), with NaN, infinities and zeros.
        let xs: Vec<f32> = (0..37)
            .map(|i| match i {
                3 => f32::NAN,
                5 => f32::INFINITY,
                7 => f32::NEG_INFINITY,
                11 => 0.0,
                13 => -1e-30,
                _ => (i as f32 - 18.0) * 0.37,
            })
            .collect();
        let mut got = xs.clone();
        Activation::Relu.apply(&mut got);
        let want: Vec<u32> = xs.iter().map(|x| x.max(0.0).to_bits()).collect();
        assert_eq!(got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), want);
        let mut d: Vec<f32> = (0..37).map(|i| i as f32 + 0.5).collect();
        let want: Vec<f32> = d
            .iter()
            .zip(&got)
            .map(|(&d, &y)| if y > 0.0 { d } else { 0.0 })
            .collect();
        Activation::Relu.backprop(&got, &mut d);
        assert_eq!(d, want);
    }
}
