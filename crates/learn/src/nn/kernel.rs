//! The one matrix kernel of the MLP: `C (+)= A·B` (or `Aᵀ·B`) with register blocking,
//! compiled three times (baseline x86-64, AVX2 and AVX-512F, picked at run time).
//!
//! Every output element is accumulated in the same order (`init`, then `i = 0..k`), with
//! separate multiplies and adds (no FMA) in every code path, so results are
//! bit-identical across the AVX-512, AVX2 and baseline paths, block shapes, the `A` /
//! `Aᵀ` forms and machines.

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

/// How `A` is laid out: element `(row, i)` is `a[row · rs + i · cs]`: `(k, 1)` for `A`,
/// `(1, rows)` for `Aᵀ`. The inner loops read `A` and `B` unchecked: [`gemm`] and
/// [`gemm_at`] assert the lengths once, and every private function below is called only
/// through them (or by the tests with consistent sizes).
#[derive(Clone, Copy)]
struct Strides {
    rs: usize,
    cs: usize,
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
    dispatch(a, Strides { rs: k, cs: 1 }, b, c, rows, k, n, init);
}

/// `C = init + Aᵀ·B` for `A` stored `k × rows` (so `C[r, :] = init + Σ_i A[i, r] · B[i, :]`),
/// `B` `k × n`, `C` `rows × n`: the weight gradient `xᵀ·δ` without transposing `x`. Fast
/// where `n` is small (an output layer's 1-3 columns: 16 rows per vector); for wide `n`,
/// transposing `A` and calling [`gemm`] is faster.
pub(crate) fn gemm_at(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    assert!(a.len() >= rows * k && b.len() >= k * n && c.len() >= rows * n);
    dispatch(a, Strides { rs: 1, cs: rows }, b, c, rows, k, n, init);
}

#[allow(clippy::too_many_arguments)]
fn dispatch(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { gemm_avx512(a, st, b, c, rows, k, n, init) };
            return;
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { gemm_avx2(a, st, b, c, rows, k, n, init) };
            return;
        }
    }
    gemm_body::<2, 16>(a, st, b, c, rows, k, n, init);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_avx512(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    // 8 rows × 32 columns: 16 zmm accumulators (measured 42-46 GMAC/s at 64×64 layers
    // against 20-36 for the AVX2 4 × 16 block, on the 2-core Xeon).
    gemm_body::<8, 32>(a, st, b, c, rows, k, n, init);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_avx2(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    gemm_body::<4, 16>(a, st, b, c, rows, k, n, init);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gemm_body<const RB: usize, const NB: usize>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    let full = rows / RB * RB;
    let o = n / NB * NB;
    let full16 = rows / 16 * 16;
    if st.cs == 1 {
        rows_block::<RB, NB, false>(a, st, b, c, 0, full, k, n, init);
        rows_block::<1, NB, false>(a, st, b, c, full, rows, k, n, init);
        rem_cols::<RB, false>(a, st, b, c, 0, full, o, k, n, init);
        rem_cols::<1, false>(a, st, b, c, full, rows, o, k, n, init);
    } else {
        rows_block::<RB, NB, true>(a, st, b, c, 0, full, k, n, init);
        rows_block::<1, NB, true>(a, st, b, c, full, rows, k, n, init);
        rem_cols::<16, true>(a, st, b, c, 0, full16, o, k, n, init);
        rem_cols::<1, true>(a, st, b, c, full16, rows, o, k, n, init);
    }
}

#[inline(always)]
fn start(init: Init<'_>, c: &[f32], idx: usize, col: usize) -> f32 {
    match init {
        Init::Bias(bias) => bias[col],
        Init::Zero => 0.0,
        Init::Accumulate => c[idx],
    }
}

/// Full `NB`-column blocks of rows `r0..r1` (`r1 - r0` a multiple of `RB`).
#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn rows_block<const RB: usize, const NB: usize, const T: bool>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    r0: usize,
    r1: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    // Constant strides for each form, so the compiler can fold them.
    let (rs, cs) = if T { (1, st.cs) } else { (st.rs, 1) };
    let mut r = r0;
    while r + RB <= r1 {
        let mut o = 0;
        while o + NB <= n {
            let mut acc = [[0.0f32; NB]; RB];
            for rr in 0..RB {
                for j in 0..NB {
                    acc[rr][j] = start(init, c, (r + rr) * n + o + j, o + j);
                }
            }
            for i in 0..k {
                // SAFETY: `gemm`/`gemm_at` asserted `b.len() >= k·n`, and `o + NB <= n`.
                let brow = unsafe { &*b.as_ptr().add(i * n + o).cast::<[f32; NB]>() };
                for rr in 0..RB {
                    // SAFETY: `gemm`/`gemm_at` asserted `a.len() >= rows·k`, and every
                    // `(row, i)` with `row < rows`, `i < k` maps below it (see `Strides`).
                    let x = unsafe { *a.get_unchecked((r + rr) * rs + i * cs) };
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
        r += RB;
    }
}

/// Columns `o..n` (past the last full `NB` block: an output layer's 1-3) of rows
/// `r0..r1` (`r1 - r0` a multiple of `R`), one chain per row and column accumulating
/// `init + Σ_i A[r, i] · B[i, col]` in `i` order, `R` rows interleaved: under `T` the `R`
/// rows' values of `Aᵀ` are contiguous, so the chains run side by side in one vector.
#[inline(always)]
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn rem_cols<const R: usize, const T: bool>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    r0: usize,
    r1: usize,
    o: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    if o >= n {
        return;
    }
    let (rs, cs) = if T { (1, st.cs) } else { (st.rs, 1) };
    let mut r = r0;
    while r + R <= r1 {
        for col in o..n {
            let mut acc: [f32; R] =
                std::array::from_fn(|rr| start(init, c, (r + rr) * n + col, col));
            for i in 0..k {
                // SAFETY: as in `rows_block` (`col < n`, `row < rows`, `i < k`).
                let bv = unsafe { *b.get_unchecked(i * n + col) };
                for rr in 0..R {
                    // SAFETY: as above.
                    let x = unsafe { *a.get_unchecked((r + rr) * rs + i * cs) };
                    acc[rr] += x * bv;
                }
            }
            for rr in 0..R {
                c[(r + rr) * n + col] = acc[rr];
            }
        }
        r += R;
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
        for (rows, k, n) in [
            (7, 5, 3),
            (8, 64, 64),
            (5, 9, 33),
            (1, 1, 1),
            (130, 6, 64),
            (19, 70, 97),
        ] {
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
            let st = Strides { rs: k, cs: 1 };
            for (rb, nb) in [(2, 16), (4, 16), (8, 32)] {
                let mut base = vec![0.0; rows * n];
                match (rb, nb) {
                    (2, 16) => {
                        gemm_body::<2, 16>(&a, st, &b, &mut base, rows, k, n, Init::Bias(&bias))
                    }
                    (4, 16) => {
                        gemm_body::<4, 16>(&a, st, &b, &mut base, rows, k, n, Init::Bias(&bias))
                    }
                    _ => gemm_body::<8, 32>(&a, st, &b, &mut base, rows, k, n, Init::Bias(&bias)),
                }
                assert_eq!(base, want, "{rows}x{k}x{n} block {rb}x{nb}");
            }
            // Aᵀ stored k × rows gives the same bits.
            let mut a_t = vec![0.0; rows * k];
            transpose(&a, &mut a_t, rows, k);
            let mut got_t = vec![0.0; rows * n];
            gemm_at(&a_t, &b, &mut got_t, rows, k, n, Init::Bias(&bias));
            assert_eq!(got_t, want, "Aᵀ {rows}x{k}x{n}");
            // Accumulating onto a copy of the bias gives the same bits.
            let mut acc: Vec<f32> = (0..rows * n).map(|i| bias[i % n]).collect();
            gemm(&a, &b, &mut acc, rows, k, n, Init::Accumulate);
            assert_eq!(acc, want);
        }
    }
}
