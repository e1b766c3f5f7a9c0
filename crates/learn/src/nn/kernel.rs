//! The one matrix kernel of the MLP: `C (+)= A·B` (or `Aᵀ·B`) with register blocking,
//! compiled three times (baseline x86-64, AVX2 and AVX-512F, picked at run time), with
//! ReLU optionally fused into its stores ([`gemm_relu`]); an AVX-512 `Aᵀ·B` for the
//! hidden layers' weight gradients ([`gemm_at_acc_wide`]); an AVX-512 path for output
//! layers of 1-4 columns that transposes `A`'s 16 × 16 tiles in registers
//! (`narrow_avx512`); and the tiled [`transpose`].
//!
//! Every output element is accumulated in the same order (`init`, then `i = 0..k`), with
//! separate multiplies and adds (no FMA) in every code path, so results are
//! bit-identical across the AVX-512, AVX2 and baseline paths, block shapes, the `A` /
//! `Aᵀ` forms and machines. (FMA would not raise the peak either: on Zen 4 a 512-bit
//! multiply and a 512-bit add issue in the same cycle on separate pipes, the throughput
//! of one 512-bit FMA; on Zen 5 two of each, the throughput of two. On a Zen 5 at
//! 3.8 GHz the hidden 64-wide products run at 120–123 GMAC/s, that peak.)
//! `examples/kernel_shapes` in `pherl-bench` times each product of a TD3 update.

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
    dispatch::<false>(a, Strides { rs: k, cs: 1 }, b, c, rows, k, n, init);
}

/// [`gemm`] followed by ReLU (`max(x, 0)`, as `Activation::Relu`), applied to each
/// block as it is stored, while it is still in registers (a hidden layer's forward
/// pass without a second sweep over its activations). The same bits as [`gemm`] and
/// then `Activation::Relu.apply`.
pub(crate) fn gemm_relu(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    assert!(a.len() >= rows * k && b.len() >= k * n && c.len() >= rows * n);
    dispatch::<true>(a, Strides { rs: k, cs: 1 }, b, c, rows, k, n, init);
}

/// `C = init + Aᵀ·B` for `A` stored `k × rows` (so `C[r, :] = init + Σ_i A[i, r] · B[i, :]`),
/// `B` `k × n`, `C` `rows × n`: the weight gradient `xᵀ·δ` without transposing `x`. Fast
/// where `n` is small (an output layer's 1-3 columns: 16 rows per vector); for wide `n`,
/// [`gemm_at_acc_wide`] (AVX-512), or transposing `A` and calling [`gemm`], is faster.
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
    dispatch::<false>(a, Strides { rs: 1, cs: rows }, b, c, rows, k, n, init);
}

/// `C += Aᵀ·B` for `A` stored `k × rows` (row stride `rows`), `B` `k × n`, `C` `rows ×
/// n`: [`gemm_at`] for a hidden layer's weight gradient `xᵀ·δ` (`rows` the layer's
/// inputs, `k` the batch, `n` its outputs), without transposing `x` first. Returns
/// false (and does nothing) unless the CPU has AVX-512F and either `rows` is a multiple
/// of 4 and `n` of 64, or `rows` of 8 and `n` of 32; the caller then transposes and
/// calls [`gemm`].
///
/// The same register blocks (4 × 64, else 8 × 32) and the same `i`-ordered chains as
/// [`gemm`]'s AVX-512 path, with the values of `A` that a step broadcasts read from one
/// row of `x` (contiguous) instead of rows of its transpose: the same bits. Written
/// with intrinsics because the generic loop's `Aᵀ` form is vectorised by the compiler
/// across the rows and then runs out of registers (measured 0.6 GMAC/s).
pub(crate) fn gemm_at_acc_wide(
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let wide64 = rows.is_multiple_of(4) && n.is_multiple_of(64);
        let wide32 = rows.is_multiple_of(8) && n.is_multiple_of(32);
        if (wide64 || wide32) && std::is_x86_feature_detected!("avx512f") {
            assert!(a.len() >= rows * k && b.len() >= k * n && c.len() >= rows * n);
            // SAFETY: AVX-512F is present (checked above); the lengths are asserted, and
            // the block shape divides `rows` and `n`.
            let st = Strides { rs: 1, cs: rows };
            unsafe {
                if wide64 {
                    blocks_avx512::<4, 4, false>(a, st, b, c, rows, k, n, Init::Accumulate);
                } else {
                    blocks_avx512::<8, 2, false>(a, st, b, c, rows, k, n, Init::Accumulate);
                }
            }
            return true;
        }
    }
    let _ = (a, b, c, rows, k, n);
    false
}

#[allow(clippy::too_many_arguments)]
fn dispatch<const RELU: bool>(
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
            unsafe { gemm_avx512::<RELU>(a, st, b, c, rows, k, n, init) };
            return;
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { gemm_avx2::<RELU>(a, st, b, c, rows, k, n, init) };
            return;
        }
    }
    gemm_body::<2, 16, RELU>(a, st, b, c, rows, k, n, init);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_avx512<const RELU: bool>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    // 16 zmm accumulators: 4 rows × 64 columns where the width allows, else 8 × 32. A
    // step broadcasts one value of `A` per row, and on Zen 4 those broadcasts take
    // issue slots from the multiplies and adds: 4 per 16 multiply-add pairs instead of
    // 8 measured 37-40 against 34-36 GMAC/s at the 64 × 64 layers (`kernel_shapes`,
    // three alternating rounds; the peak without FMA is 16 MAC a cycle, 41 GMAC/s at
    // that Zen 4's 2.55 GHz). (8 × 32 measured 42-46 GMAC/s against 20-36 for the
    // AVX2 4 × 16 block on the 2-core Xeon of earlier sessions.)
    // The 4 × 64 block is written with intrinsics: the generic `rows_block::<4, 64>`
    // made the crate's test-profile build take 58 s instead of 6 (LLVM on 4 × 64-element
    // arrays), on the critical path of every build.
    if st.cs == 1 && n.is_multiple_of(64) {
        let full = rows / 4 * 4;
        // SAFETY: AVX-512F is enabled here; `gemm` asserted the lengths, `full` is a
        // multiple of 4 and `n` of 64.
        unsafe { blocks_avx512::<4, 4, RELU>(a, st, b, c, full, k, n, init) };
        rows_block::<1, 32, false, RELU>(a, st, b, c, full, rows, k, n, init);
    } else if !RELU && st.cs == 1 && (1..=4).contains(&n) {
        // An output layer's 1-4 columns.
        let rows16 = rows / 16 * 16;
        // SAFETY: AVX-512F is enabled here; `gemm` asserted the lengths, `rows16` is a
        // multiple of 16 and `n` is `N`.
        unsafe {
            match n {
                1 => narrow_avx512::<1>(a, st.rs, b, c, rows16, k, init),
                2 => narrow_avx512::<2>(a, st.rs, b, c, rows16, k, init),
                3 => narrow_avx512::<3>(a, st.rs, b, c, rows16, k, init),
                _ => narrow_avx512::<4>(a, st.rs, b, c, rows16, k, init),
            }
        }
        rem_cols::<1, false>(a, st, b, c, rows16, rows, 0, k, n, init);
    } else {
        gemm_body::<8, 32, RELU>(a, st, b, c, rows, k, n, init);
    }
}

/// Rows `0..rows16` (a multiple of 16) of `C = init + A·B` for `C` of `N <= 4` columns
/// (an output layer) and `A` with row stride `rs`: each 16 × 16 tile of `A` is
/// transposed in registers ([`transpose16`]), so that the 16 rows' chains of a column
/// run side by side in one vector, each `init`, then `i = 0..k` in order with separate
/// multiplies and adds: the same bits as [`rem_cols`] (and the naive loop), without
/// [`rem_cols_tiled`]'s round trip of the tile through memory (measured 9.8 µs for a
/// 512 × 64 × 1 product, as long as the tile's transposes and stores).
///
/// # Safety
/// AVX-512F must be available; `a.len() >= rows16 · rs` with `rs >= k`, `b.len() >=
/// k·N`, `c.len() >= rows16·N`; under `Init::Bias` the bias has `N` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn narrow_avx512<const N: usize>(
    a: &[f32],
    rs: usize,
    b: &[f32],
    c: &mut [f32],
    rows16: usize,
    k: usize,
    init: Init<'_>,
) {
    use std::arch::x86_64::*;
    let step = |acc: &mut [__m512; N], t: __m512, i: usize| {
        for (col, v) in acc.iter_mut().enumerate() {
            // SAFETY: `i < k` and `col < N`, within `b.len() >= k·N`.
            let bv = _mm512_set1_ps(unsafe { *b.get_unchecked(i * N + col) });
            *v = _mm512_add_ps(*v, _mm512_mul_ps(t, bv));
        }
    };
    for r in (0..rows16).step_by(16) {
        let mut acc = [_mm512_setzero_ps(); N];
        for (col, v) in acc.iter_mut().enumerate() {
            let s: [f32; 16] = std::array::from_fn(|l| start(init, c, (r + l) * N + col, col));
            // SAFETY: 16 floats.
            *v = unsafe { _mm512_loadu_ps(s.as_ptr()) };
        }
        for i0 in (0..k).step_by(16) {
            let kc = (k - i0).min(16);
            let mask: __mmask16 = u16::MAX >> (16 - kc);
            // SAFETY: row `r + l < rows16`, columns `i0 .. i0 + kc <= k <= rs` (the
            // masked lanes are not read).
            let rows_v: [__m512; 16] = std::array::from_fn(|l| unsafe {
                _mm512_maskz_loadu_ps(mask, a.as_ptr().add((r + l) * rs + i0))
            });
            let t = transpose16(rows_v);
            // A full chunk by a loop of constant length, which the compiler unrolls with
            // `t` in registers; a variable `kc` there puts `t` on the stack (measured:
            // the 512 × 64 × 2 product 6.3–9.8 µs this way, 7.2–10.3 µs with one
            // `t[..kc]` loop, six alternating rounds). The tail stops at `kc` (a zero
            // term would not leave every sum's bits alone: −0 + 0 = +0).
            if kc == 16 {
                for (j, &tj) in t.iter().enumerate() {
                    step(&mut acc, tj, i0 + j);
                }
            } else {
                for (j, &tj) in t[..kc].iter().enumerate() {
                    step(&mut acc, tj, i0 + j);
                }
            }
        }
        for (col, v) in acc.iter().enumerate() {
            let mut s = [0.0f32; 16];
            // SAFETY: 16 floats.
            unsafe { _mm512_storeu_ps(s.as_mut_ptr(), *v) };
            for (l, &x) in s.iter().enumerate() {
                c[(r + l) * N + col] = x;
            }
        }
    }
}

/// Rows `0..rows_rb` (a multiple of `RB`) of `C = init + A·B` (then ReLU if `RELU`) in
/// register blocks of `RB` rows × `NV` vectors of 16 columns, `A`'s element `(row, i)` at
/// `a[row · rs + i · cs]` (see [`Strides`]): the same `i`-ordered chains of separate
/// multiplies and adds as [`rows_block`], and ReLU by the same `f32::max` on the stored
/// block, so the same bits. The AVX-512 path's 4 × 64 block of `A·B` and the wide `Aᵀ`
/// kernel (4 × 64, else 8 × 32) are this function.
///
/// # Safety
/// AVX-512F must be available; every `(row, i)` with `row < rows_rb`, `i < k` maps
/// inside `a`; `b.len() >= k·n`, `c.len() >= rows_rb·n`, `n % (16·NV) == 0`; under
/// `Init::Bias` the bias has `n` values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn blocks_avx512<const RB: usize, const NV: usize, const RELU: bool>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows_rb: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    use std::arch::x86_64::*;
    let (ap, bp) = (a.as_ptr(), b.as_ptr());
    let w = 16 * NV;
    for r in (0..rows_rb).step_by(RB) {
        for o in (0..n).step_by(w) {
            let mut acc = [[_mm512_setzero_ps(); NV]; RB];
            for (rr, row) in acc.iter_mut().enumerate() {
                let from = match init {
                    Init::Bias(bias) => &bias[o..o + w],
                    Init::Zero => continue,
                    Init::Accumulate => &c[(r + rr) * n + o..(r + rr) * n + o + w],
                };
                for (v, x) in row.iter_mut().enumerate() {
                    // SAFETY: `16·v + 16 <= w = from.len()`.
                    *x = unsafe { _mm512_loadu_ps(from.as_ptr().add(16 * v)) };
                }
            }
            // SAFETY: row `r + rr < rows_rb`, `i < k` (mapped inside `a` by the caller)
            // and column `o + w <= n` stay within the lengths the caller guarantees.
            unsafe {
                for i in 0..k {
                    let brow = bp.add(i * n + o);
                    let mut bv = [_mm512_setzero_ps(); NV];
                    for (v, x) in bv.iter_mut().enumerate() {
                        *x = _mm512_loadu_ps(brow.add(16 * v));
                    }
                    let acol = ap.add(r * st.rs + i * st.cs);
                    for (rr, row) in acc.iter_mut().enumerate() {
                        let x = _mm512_set1_ps(*acol.add(rr * st.rs));
                        for (acc_v, b_v) in row.iter_mut().zip(&bv) {
                            *acc_v = _mm512_add_ps(*acc_v, _mm512_mul_ps(x, *b_v));
                        }
                    }
                }
            }
            for (rr, row) in acc.iter().enumerate() {
                let out = &mut c[(r + rr) * n + o..(r + rr) * n + o + w];
                for (v, x) in row.iter().enumerate() {
                    // SAFETY: `16·v + 16 <= w = out.len()`.
                    unsafe { _mm512_storeu_ps(out.as_mut_ptr().add(16 * v), *x) };
                }
                if RELU {
                    out.iter_mut().for_each(|x| *x = x.max(0.0));
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_avx2<const RELU: bool>(
    a: &[f32],
    st: Strides,
    b: &[f32],
    c: &mut [f32],
    rows: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    gemm_body::<4, 16, RELU>(a, st, b, c, rows, k, n, init);
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gemm_body<const RB: usize, const NB: usize, const RELU: bool>(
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
        rows_block::<RB, NB, false, RELU>(a, st, b, c, 0, full, k, n, init);
        rows_block::<1, NB, false, RELU>(a, st, b, c, full, rows, k, n, init);
        rem_cols_tiled(a, st.rs, b, c, full16, o, k, n, init);
        rem_cols::<1, false>(a, st, b, c, full16, rows, o, k, n, init);
    } else {
        rows_block::<RB, NB, true, RELU>(a, st, b, c, 0, full, k, n, init);
        rows_block::<1, NB, true, RELU>(a, st, b, c, full, rows, k, n, init);
        rem_cols::<16, true>(a, st, b, c, 0, full16, o, k, n, init);
        rem_cols::<1, true>(a, st, b, c, full16, rows, o, k, n, init);
    }
    if RELU && o < n {
        // The columns past the last full block, which `rows_block` did not store.
        for row in c[..rows * n].chunks_exact_mut(n) {
            row[o..].iter_mut().for_each(|x| *x = x.max(0.0));
        }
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
fn rows_block<const RB: usize, const NB: usize, const T: bool, const RELU: bool>(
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
            // The block's start, a row at a time (one vector copy per row, not a
            // per-element `match`: that was about half the time of a first layer's
            // k = 9-11 product, and nearly all of a k = 1 one).
            let mut acc = [[0.0f32; NB]; RB];
            match init {
                Init::Bias(bias) => {
                    let bv: [f32; NB] = bias[o..o + NB].try_into().expect("NB columns");
                    acc.iter_mut().for_each(|row| *row = bv);
                }
                Init::Zero => {}
                Init::Accumulate => {
                    for (rr, row) in acc.iter_mut().enumerate() {
                        let at = (r + rr) * n + o;
                        row.copy_from_slice(&c[at..at + NB]);
                    }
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
                if RELU {
                    acc[rr].iter_mut().for_each(|x| *x = x.max(0.0));
                }
                c[(r + rr) * n + o..(r + rr) * n + o + NB].copy_from_slice(&acc[rr]);
            }
            o += NB;
        }
        r += RB;
    }
}

/// Columns `o..n` of rows `0..rows16` (a multiple of 16) of `C = init + A·B` for `A`
/// with row stride `rs`: each 16-row block of `A` is transposed, `KC` columns at a
/// time, into a tile where the 16 rows' values of each `i` are contiguous, and
/// [`rem_cols`]' `Aᵀ` form runs the 16 rows' chains side by side in one vector. Each
/// chain still accumulates `init + Σ_i A[r, i] · B[i, col]` in `i` order (a later `KC`
/// chunk continues from the stored partial sum, which is the same `f32`), so the bits
/// equal the row-by-row chains'. An output layer's 1-3 columns were 8 scalar chains at
/// a time, as long per output layer as the 64 × 64 layer before it at batch 512.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rem_cols_tiled(
    a: &[f32],
    rs: usize,
    b: &[f32],
    c: &mut [f32],
    rows16: usize,
    o: usize,
    k: usize,
    n: usize,
    init: Init<'_>,
) {
    const KC: usize = 64;
    if o >= n || k == 0 {
        return;
    }
    let mut tile = [0.0f32; 16 * KC];
    for r in (0..rows16).step_by(16) {
        for i0 in (0..k).step_by(KC) {
            let kc = KC.min(k - i0);
            transpose_strided(&a[r * rs + i0..], rs, &mut tile, 16, kc);
            let at = if i0 == 0 { init } else { Init::Accumulate };
            let st = Strides { rs: 1, cs: 16 };
            rem_cols::<16, true>(
                &tile,
                st,
                &b[i0 * n..],
                &mut c[r * n..],
                0,
                16,
                o,
                kc,
                n,
                at,
            );
        }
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

/// `dst` (`cols × rows`) = transpose of `src` (`rows × cols`): full 16 × 16 tiles in
/// AVX-512 registers where the CPU has it, the edges (and other CPUs) element by
/// element in 16 × 16 tiles. A pure copy, so every path gives the same bits.
///
/// The backward pass transposes its 512 × 64 activations for each weight gradient. The
/// plain row-by-row loop wrote 64 lines 2 KiB apart per source row, which fall into two
/// L1 sets and evict each other: about 3 ns an element, as long as the 512 × 64 × 64
/// product the transpose feeds (measured by `examples/kernel_shapes`).
pub(crate) fn transpose(src: &[f32], dst: &mut [f32], rows: usize, cols: usize) {
    transpose_strided(src, cols, dst, rows, cols);
}

/// [`transpose`] of the `rows × cols` block of `src` whose rows start `ss` floats
/// apart (`ss >= cols`) into `dst` (`cols × rows`, contiguous).
fn transpose_strided(src: &[f32], ss: usize, dst: &mut [f32], rows: usize, cols: usize) {
    if rows == 0 || cols == 0 {
        return;
    }
    assert!(ss >= cols && src.len() >= (rows - 1) * ss + cols && dst.len() >= rows * cols);
    const T: usize = 16;
    #[cfg(target_arch = "x86_64")]
    let simd = std::is_x86_feature_detected!("avx512f");
    for r0 in (0..rows).step_by(T) {
        let r1 = (r0 + T).min(rows);
        for c0 in (0..cols).step_by(T) {
            let c1 = (c0 + T).min(cols);
            #[cfg(target_arch = "x86_64")]
            if simd && r1 - r0 == T && c1 - c0 == T {
                // SAFETY: AVX-512F is present (checked above); the tile's 16 source rows
                // `r0..r1` at columns `c0..c1` and destination rows `c0..c1` at columns
                // `r0..r1` lie within the lengths asserted above.
                unsafe {
                    tile16_avx512(
                        src.as_ptr().add(r0 * ss + c0),
                        ss,
                        dst.as_mut_ptr().add(c0 * rows + r0),
                        rows,
                    )
                };
                continue;
            }
            for c in c0..c1 {
                let out = &mut dst[c * rows + r0..c * rows + r1];
                for (k, o) in out.iter_mut().enumerate() {
                    *o = src[(r0 + k) * ss + c];
                }
            }
        }
    }
}

/// Transposes the 16 × 16 tile at `src` (row stride `ss` floats) into `dst` (row stride
/// `ds`): 32-bit then 64-bit interleaves give, per group of 4 rows, 4 registers whose
/// 128-bit lane `l` holds column `4l + c` of those rows; two rounds of 128-bit lane
/// shuffles then transpose the 4 × 4 grid of lanes.
///
/// # Safety
/// AVX-512F must be available; `src + k·ss .. + 16` and `dst + j·ds .. + 16` must be
/// valid for `k, j < 16`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tile16_avx512(src: *const f32, ss: usize, dst: *mut f32, ds: usize) {
    use std::arch::x86_64::*;
    // SAFETY: the caller guarantees the 16 rows of 16 floats at `src` and `dst`.
    unsafe {
        let r: [__m512; 16] = std::array::from_fn(|k| _mm512_loadu_ps(src.add(k * ss)));
        for (j, v) in transpose16(r).iter().enumerate() {
            _mm512_storeu_ps(dst.add(j * ds), *v);
        }
    }
}

/// The 16 × 16 transpose of [`tile16_avx512`] in registers: `r[k]` row `k` of the tile,
/// the result's `j` its column `j`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose16(r: [std::arch::x86_64::__m512; 16]) -> [std::arch::x86_64::__m512; 16] {
    use std::arch::x86_64::*;
    // t[2p] lane l = [M(2p, 4l), M(2p+1, 4l), M(2p, 4l+1), M(2p+1, 4l+1)], t[2p+1]
    // the same for columns 4l+2, 4l+3.
    let t: [__m512; 16] = std::array::from_fn(|k| {
        let (a, b) = (r[k & !1], r[k | 1]);
        if k & 1 == 0 {
            _mm512_unpacklo_ps(a, b)
        } else {
            _mm512_unpackhi_ps(a, b)
        }
    });
    // u[4g + c] lane l = rows 4g..4g+4 of column 4l + c.
    let u: [__m512; 16] = std::array::from_fn(|k| {
        let (g, c) = (k / 4, k % 4);
        let (a, b) = (
            _mm512_castps_pd(t[4 * g + c / 2]),
            _mm512_castps_pd(t[4 * g + 2 + c / 2]),
        );
        _mm512_castpd_ps(if c % 2 == 0 {
            _mm512_unpacklo_pd(a, b)
        } else {
            _mm512_unpackhi_pd(a, b)
        })
    });
    let mut out = [_mm512_setzero_ps(); 16];
    for c in 0..4 {
        let (u0, u1, u2, u3) = (u[c], u[4 + c], u[8 + c], u[12 + c]);
        let v0 = _mm512_shuffle_f32x4::<0x44>(u0, u1);
        let v1 = _mm512_shuffle_f32x4::<0xEE>(u0, u1);
        let v2 = _mm512_shuffle_f32x4::<0x44>(u2, u3);
        let v3 = _mm512_shuffle_f32x4::<0xEE>(u2, u3);
        // Column 4l + c of the tile.
        out[c] = _mm512_shuffle_f32x4::<0x88>(v0, v2);
        out[4 + c] = _mm512_shuffle_f32x4::<0xDD>(v0, v2);
        out[8 + c] = _mm512_shuffle_f32x4::<0x88>(v1, v3);
        out[12 + c] = _mm512_shuffle_f32x4::<0xDD>(v1, v3);
    }
    out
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
    fn transpose_moves_every_element_to_its_place() {
        // Full tiles (the AVX-512 path), edges, and shapes smaller than a tile.
        for (rows, cols) in [
            (512, 64),
            (64, 64),
            (37, 50),
            (16, 16),
            (5, 3),
            (1, 17),
            (48, 11),
        ] {
            let src: Vec<f32> = (0..rows * cols).map(|i| i as f32 * 0.5 - 7.0).collect();
            let mut dst = vec![f32::NAN; rows * cols];
            transpose(&src, &mut dst, rows, cols);
            for r in 0..rows {
                for c in 0..cols {
                    assert_eq!(
                        dst[c * rows + r].to_bits(),
                        src[r * cols + c].to_bits(),
                        "{rows}x{cols} at ({r}, {c})"
                    );
                }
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
            // Output layers: 1-2 columns over many rows, k across two tile chunks.
            (512, 64, 1),
            (48, 130, 2),
            (37, 11, 4),
            (33, 64, 3),
            (40, 17, 1),
            (16, 3, 2),
            // Hidden-layer weight gradients (the wide Aᵀ kernel, both blocks).
            (64, 512, 64),
            (16, 7, 32),
            (12, 5, 128),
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
            type Body = fn(&[f32], Strides, &[f32], &mut [f32], usize, usize, usize, Init<'_>);
            for (block, body) in [
                ("2x16", gemm_body::<2, 16, false> as Body),
                ("4x16", gemm_body::<4, 16, false>),
                ("8x32", gemm_body::<8, 32, false>),
            ] {
                let mut base = vec![0.0; rows * n];
                body(&a, st, &b, &mut base, rows, k, n, Init::Bias(&bias));
                assert_eq!(base, want, "{rows}x{k}x{n} block {block}");
            }
            // Aᵀ stored k × rows gives the same bits.
            let mut a_t = vec![0.0; rows * k];
            transpose(&a, &mut a_t, rows, k);
            let mut got_t = vec![0.0; rows * n];
            gemm_at(&a_t, &b, &mut got_t, rows, k, n, Init::Bias(&bias));
            assert_eq!(got_t, want, "Aᵀ {rows}x{k}x{n}");
            // The wide Aᵀ weight-gradient kernel (where it applies) accumulates the
            // same bits as gemm onto the same start.
            let mut start: Vec<f32> = (0..rows * n).map(|i| (i % 13) as f32 - 6.0).collect();
            let mut want_acc = start.clone();
            gemm(&a, &b, &mut want_acc, rows, k, n, Init::Accumulate);
            let handled = gemm_at_acc_wide(&a_t, &b, &mut start, rows, k, n);
            #[cfg(target_arch = "x86_64")]
            let applies = (rows.is_multiple_of(8) && n.is_multiple_of(32)
                || rows.is_multiple_of(4) && n.is_multiple_of(64))
                && std::is_x86_feature_detected!("avx512f");
            #[cfg(not(target_arch = "x86_64"))]
            let applies = false;
            assert_eq!(handled, applies, "wide Aᵀ kernel taken for {rows}x{k}x{n}");
            if handled {
                assert_eq!(start, want_acc, "wide Aᵀ {rows}x{k}x{n}");
            }
            // ReLU fused into the stores: the same bits as the product, then ReLU.
            let mut fused = vec![0.0; rows * n];
            gemm_relu(&a, &b, &mut fused, rows, k, n, Init::Bias(&bias));
            let relu: Vec<u32> = want.iter().map(|x| x.max(0.0).to_bits()).collect();
            assert_eq!(fused.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), relu);
            // Starting from zero: the naive loop with a zero bias.
            let mut want0 = vec![0.0; rows * n];
            naive(&a, &b, &mut want0, rows, k, n, &vec![0.0; n]);
            let mut got0 = vec![f32::NAN; rows * n];
            gemm(&a, &b, &mut got0, rows, k, n, Init::Zero);
            assert_eq!(got0, want0, "zero start {rows}x{k}x{n}");
            // Accumulating onto a copy of the bias gives the same bits.
            let mut acc: Vec<f32> = (0..rows * n).map(|i| bias[i % n]).collect();
            gemm(&a, &b, &mut acc, rows, k, n, Init::Accumulate);
            assert_eq!(acc, want);
        }
    }
}
