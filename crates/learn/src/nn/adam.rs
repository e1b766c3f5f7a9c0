//! Adam (Kingma & Ba 2015) with PyTorch's bias correction, plus global-norm gradient
//! clipping shared across several parameter vectors.

/// Adam optimiser state for one flat parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator epsilon.
    pub eps: f32,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// Fresh state for `n` parameters (betas 0.9 / 0.999).
    pub fn new(n: usize, lr: f32, eps: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One update `p -= lr/bc1 · m / (sqrt(v)/sqrt(bc2) + eps)` with gradients
    /// `grad_scale · grads` (the scale carries gradient clipping).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], grad_scale: f32) {
        debug_assert_eq!(params.len(), self.m.len());
        debug_assert_eq!(grads.len(), self.m.len());
        self.t += 1;
        let t = self.t as i32;
        let bc1 = 1.0 - (self.beta1 as f64).powi(t);
        let bc2 = 1.0 - (self.beta2 as f64).powi(t);
        let step_size = (self.lr as f64 / bc1) as f32;
        let inv_sqrt_bc2 = (1.0 / bc2.sqrt()) as f32;
        let k = StepConsts {
            b1: self.beta1,
            b2: self.beta2,
            eps: self.eps,
            step_size,
            inv_sqrt_bc2,
            grad_scale,
        };
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                unsafe { update_avx512(params, grads, &mut self.m, &mut self.v, k) };
                return;
            }
        }
        update(params, grads, &mut self.m, &mut self.v, k);
    }
}

/// The constants of one Adam step.
#[derive(Clone, Copy)]
struct StepConsts {
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    inv_sqrt_bc2: f32,
    grad_scale: f32,
}

/// The element-wise Adam update (every operation IEEE-exact, so vectorising it at any
/// width gives the same bits).
#[inline(always)]
fn update(params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32], k: StepConsts) {
    for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
        let g = g * k.grad_scale;
        *m = k.b1 * *m + (1.0 - k.b1) * g;
        *v = k.b2 * *v + (1.0 - k.b2) * g * g;
        *p -= k.step_size * *m / (v.sqrt() * k.inv_sqrt_bc2 + k.eps);
    }
}

/// [`update`] compiled for AVX-512 (16 lanes of the same operations).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn update_avx512(
    params: &mut [f32],
    grads: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    k: StepConsts,
) {
    update(params, grads, m, v, k);
}

/// Scale that clips the global L2 norm of the concatenated `grads` to `max_norm`
/// (PyTorch `clip_grad_norm_`): `min(1, max_norm / (norm + 1e-6))`; 1 when `None`.
pub fn clip_scale(grads: &[&[f32]], max_norm: Option<f32>) -> f32 {
    let Some(max_norm) = max_norm else {
        return 1.0;
    };
    let sq: f64 = grads
        .iter()
        .flat_map(|g| g.iter())
        .map(|&g| (g as f64) * (g as f64))
        .sum();
    let norm = sq.sqrt() as f32;
    if norm > max_norm {
        max_norm / (norm + 1e-6)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_lr_against_the_gradient_sign() {
        let mut adam = Adam::new(2, 0.1, 1e-8);
        let mut p = [1.0f32, -1.0];
        adam.step(&mut p, &[3.0, -0.5], 1.0);
        // After bias correction m̂ = g, v̂ = g², so the step is lr · sign(g).
        assert!(
            (p[0] - 0.9).abs() < 1e-6 && (p[1] + 0.9).abs() < 1e-6,
            "{p:?}"
        );
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut adam = Adam::new(1, 0.05, 1e-8);
        let mut p = [5.0f32];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 2.0)];
            adam.step(&mut p, &g, 1.0);
        }
        assert!((p[0] - 2.0).abs() < 1e-2, "{p:?}");
    }

    #[test]
    fn clipping_scales_the_global_norm() {
        let a = [3.0f32];
        let b = [4.0f32];
        let s = clip_scale(&[&a, &b], Some(1.0));
        assert!((s * 5.0 - 1.0).abs() < 1e-5);
        assert_eq!(clip_scale(&[&a, &b], Some(10.0)), 1.0);
        assert_eq!(clip_scale(&[&a, &b], None), 1.0);
    }
}
