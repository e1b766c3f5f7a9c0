//! The one matrix kernel of the MLP: `C (+)= A·B` with register blocking, compiled
//! twice (baseline x86-64 and AVX2, picked at run time).
//!
//! Every output element is accumulated in the same order (`init`, then `i = 0..k`), with
//! separate multiplies and adds (no FMA) in every code path, so results are
//! bit-identical across the AVX2 and baseline paths, block shapes and machines.

/// What `C` starts from.
#[derive(Clone, Copy)]
pub(crate) enum Init<'a> {
    /// Each row starts at this vector (length `n`).
    Bias(&'a [f32]),
    /// Each row starts at zero.
    Zero,
    /// `C` accumulates onto its current contents.
    Accumulate,
}

/// `C[r, :] = init + Σ_i A[r, i] · B[i, :]` for `A` `rows × k`, `B` `k × n`, `C` `rows × n`.
pub(crate) fn gemm(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    assert!(a.len() >= rows * k && b.len() >= k * n && c.len() >= rows * n);
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { gemm_avx2(a, b, c, rows, k, n, init) };
            return;
        }
    }
    gemm_body::<2, 16>(a, b, c, rows, k, n, init);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gemm_avx2(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    gemm_body::<4, 16>(a, b, c, rows, k, n, init);
}

#[inline(always)]
fn gemm_body<const RB: usize, const NB: usize>(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    let full = rows / RB * RB;
    rows_block::<RB, NB>(a, b, c, 0, full, k, n, init);
    rows_block::<1, NB>(a, b, c, full, rows, k, n, init);
}

#[inline(always)]
fn start(init: Init<'_>, c: &[f32], idx: usize, col: usize) -> f32 {
    match init {
        Init::Bias(bias) => bias[col],
        Init::Zero => 0.0,
        Init::Accumulate => c[idx],
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn rows_block<const RB: usize, const NB: usize>(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    r0: usize,
    r1: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    let mut r = r0;
    while r + RB <= r1 {
        let arows: [&[f32]; RB] = std::array::from_fn(|rr| &a[(r + rr) * k..(r + rr + 1) * k]);
        let mut o = 0;
        while o + NB <= n {
            let mut acc = [[0.0f32; NB]; RB];
            for rr in 0..RB {
                for j in 0..NB {
                    acc[rr][j] = start(init, c, (r + rr) * n + o + j, o + j);
                }
            }
            for i in 0..k {
                let brow: &[f32; NB] = b[i * n + o..i * n + o + NB].try_into().expect("NB wide");
                for rr in 0..RB {
                    let x = arows[rr][i];
                    for j in 0..NB {
                        acc[rr][j] += x * brow[j];
                    }
                }
            }
            for rr in 0..RB {
                c[(r + rr) * n + o..(r + rr) * n + o + NB].copy_from_slice(&acc[rr]);
            }
            o += NB;
        }
        // Remaining columns: one chain per row, rows interleaved.
        for col in o..n {
            let mut s: [f32; RB] =
                std::array::from_fn(|rr| start(init, c, (r + rr) * n + col, col));
            for i in 0..k {
                let bv = b[i * n + col];
                for rr in 0..RB {
                    s[rr] += arows[rr][i] * bv;
                }
            }
            for rr in 0..RB {
                c[(r + rr) * n + col] = s[rr];
            }
        }
        r += RB;
    }
}

/// `dst` (`cols × rows`) = transpose of `src` (`rows × cols`).
pub(crate) fn transpose(src: &[f32], dst: &mut [f32], rows: usize, cols: usize) {
    for r in 0..rows {
        for c in 0..cols {
            dst[c * rows + r] = src[r * cols + c];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], c: &mut [f32], rows: usize, k: usize, n: usize, bias: &[f32]) {
        for r in 0..rows {
            for o in 0..n {
                let mut s = bias[o];
                for i in 0..k {
                    s += a[r * k + i] * b[i * n + o];
                }
                c[r * n + o] = s;
            }
        }
    }

    #[test]
    fn all_paths_agree_bit_for_bit_with_the_naive_loop() {
        for (rows, k, n) in [(7, 5, 3), (8, 64, 64), (5, 9, 33), (1, 1, 1), (130, 6, 64)] {
            let a: Vec<f32> = (0..rows * k)
                .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
                .collect();
            let b: Vec<f32> = (0..k * n)
                .map(|i| ((i * 53 % 97) as f32 - 48.0) / 11.0)
                .collect();
            let bias: Vec<f32> = (0..n).map(|i| i as f32 * 0.1).collect();
            let mut want = vec![0.0; rows * n];
            naive(&a, &b, &mut want, rows, k, n, &bias);
            let mut got = vec![0.0; rows * n];
            gemm(&a, &b, &mut got, rows, k, n, Init::Bias(&bias));
            assert_eq!(got, want, "{rows}x{k}x{n}");
            let mut base = vec![0.0; rows * n];
            gemm_body::<2, 16>(&a, &b, &mut base, rows, k, n, Init::Bias(&bias));
            assert_eq!(base, want);
            // Accumulating onto a copy of the bias gives the same bits.
            let mut acc: Vec<f32> = (0..rows * n).map(|i| bias[i % n]).collect();
            gemm(&a, &b, &mut acc, rows, k, n, Init::Accumulate);
            assert_eq!(acc, want);
        }
    }
}
