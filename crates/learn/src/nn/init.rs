//! Weight initialisation from a caller's seeded RNG: orthogonal (CleanRL's PPO),
//! Xavier-uniform and PyTorch's `nn.Linear` default (CleanRL's TD3).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// How one linear layer is initialised; biases start at zero except for `TorchDefault`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LayerInit {
    /// Orthogonal weights times `gain`, zero bias (Saxe et al. 2014).
    Orthogonal(f32),
    /// `U(-a, a)`, `a = gain · sqrt(6 / (fan_in + fan_out))`, zero bias.
    XavierUniform(f32),
    /// PyTorch `nn.Linear` default: weights and bias `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`.
    TorchDefault,
}

/// Fills `w` (`n_out × n_in`, row-major, PyTorch layout) and `b` (`n_out`).
pub fn init_layer<R: Rng>(
    init: LayerInit,
    n_in: usize,
    n_out: usize,
    w: &mut [f32],
    b: &mut [f32],
    rng: &mut R,
) {
    assert_eq!(w.len(), n_in * n_out);
    assert_eq!(b.len(), n_out);
    match init {
        LayerInit::Orthogonal(gain) => {
            orthogonal(n_out, n_in, w, rng);
            w.iter_mut().for_each(|x| *x *= gain);
            b.fill(0.0);
        }
        LayerInit::XavierUniform(gain) => {
            let a = gain * (6.0 / (n_in + n_out) as f32).sqrt();
            w.iter_mut().for_each(|x| *x = rng.random_range(-a..=a));
            b.fill(0.0);
        }
        LayerInit::TorchDefault => {
            let a = 1.0 / (n_in as f32).sqrt();
            w.iter_mut().for_each(|x| *x = rng.random_range(-a..=a));
            b.iter_mut().for_each(|x| *x = rng.random_range(-a..=a));
        }
    }
}

/// A `rows × cols` matrix with orthonormal rows (rows ≤ cols) or columns (rows > cols),
/// by modified Gram-Schmidt on Gaussian vectors (computed in f64).
fn orthogonal<R: Rng>(rows: usize, cols: usize, w: &mut [f32], rng: &mut R) {
    let (m, n) = (rows.min(cols), rows.max(cols));
    let mut vs: Vec<Vec<f64>> = Vec::with_capacity(m);
    while vs.len() < m {
        let mut v: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
        for u in &vs {
            let d: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(u).for_each(|(x, u)| *x -= d * u);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-6 {
            v.iter_mut().for_each(|x| *x /= norm);
            vs.push(v);
        }
    }
    for r in 0..rows {
        for c in 0..cols {
            w[r * cols + c] = if rows <= cols { vs[r][c] } else { vs[c][r] } as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn orthogonal_rows_and_columns_are_orthonormal() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (rows, cols) in [(3usize, 8usize), (8, 3), (5, 5)] {
            let mut w = vec![0.0; rows * cols];
            let mut b = vec![1.0; rows];
            init_layer(
                LayerInit::Orthogonal(1.0),
                cols,
                rows,
                &mut w,
                &mut b,
                &mut rng,
            );
            assert!(b.iter().all(|&x| x == 0.0));
            let (m, by_rows) = if rows <= cols {
                (rows, true)
            } else {
                (cols, false)
            };
            for i in 0..m {
                for j in 0..m {
                    let d: f32 = if by_rows {
                        (0..cols).map(|c| w[i * cols + c] * w[j * cols + c]).sum()
                    } else {
                        (0..rows).map(|r| w[r * cols + i] * w[r * cols + j]).sum()
                    };
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((d - want).abs() < 1e-5, "{rows}x{cols} ({i},{j}) = {d}");
                }
            }
        }
    }

    #[test]
    fn init_is_deterministic_per_seed() {
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut w = vec![0.0; 12];
            let mut b = vec![0.0; 3];
            init_layer(LayerInit::TorchDefault, 4, 3, &mut w, &mut b, &mut rng);
            (w, b)
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
    }
}
