//! Dense row-major matrix products: a hand-written AVX-512 kernel for the products the agent
//! networks spend their time in (`b` not transposed, a multiple of 16 columns) where the CPU
//! has AVX-512, the `gemm` crate for everything else. The one place with `unsafe`: every call checks the
//! slice lengths first.
#![allow(unsafe_code)]

use std::sync::atomic::{AtomicBool, Ordering};

/// `dst (m×n) = [dst +] op(a) (m×k) · op(b) (k×n)`, all row-major. `a_t` means `a` is stored
/// as k×m (so op(a) = aᵀ); `b_t` likewise for `b` stored as n×k.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    dst: &mut [f32],
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    accumulate: bool,
) {
    assert!(a.len() >= m * k, "lhs too small");
    // element (i, j) of op(a) lives at i*rs + j*cs
    let (a_rs, a_cs) = if a_t { (1, m) } else { (k, 1) };
    matmul_strided(dst, m, n, k, a, a_rs, a_cs, b, b_t, accumulate);
}

/// [`matmul`] with op(a)'s element (i, j) at `a[i*a_rs + j*a_cs]`: a block of columns of a
/// wider matrix, for one.
#[allow(clippy::too_many_arguments)]
pub fn matmul_strided(
    dst: &mut [f32],
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    a_rs: usize,
    a_cs: usize,
    b: &[f32],
    b_t: bool,
    accumulate: bool,
) {
    assert!(dst.len() >= m * n, "dst too small");
    assert!(b.len() >= k * n, "rhs too small");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(0.0);
        }
        return;
    }
    assert!((m - 1) * a_rs + (k - 1) * a_cs < a.len(), "lhs too small");
    #[cfg(target_arch = "x86_64")]
    if !b_t && n.is_multiple_of(16) && own_kernel() {
        // SAFETY: AVX-512F is present (checked by `own_kernel`); the asserts bound every
        // index: op(a) is m×k at strides (a_rs, a_cs), b k×n row-major, dst m×n row-major.
        unsafe {
            kernel::gemm(
                dst.as_mut_ptr(),
                m,
                n,
                k,
                a.as_ptr(),
                a_rs,
                a_cs,
                b.as_ptr(),
                accumulate,
            )
        };
        return;
    }
    let (b_rs, b_cs) = if b_t {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
    // SAFETY: the asserts above guarantee that every index the strides reach is in bounds:
    // op(a) spans m×k elements of `a`, op(b) k×n of `b`, dst m×n of `dst`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// The depth of the k blocks of [`matmul`]'s own kernel for a product over `k`: each block's
/// sum is added to dst on its own. One block up to 512 (both operands' blocks still fit in
/// L2 for the networks' widths), else blocks of 256.
#[inline]
pub fn k_block(k: usize) -> usize {
    if k <= 512 {
        k.max(1)
    } else {
        256
    }
}

static OWN_KERNEL: AtomicBool = AtomicBool::new(true);

/// Turns [`matmul`]'s own AVX-512 kernel off (every product then goes to the `gemm` crate) or
/// back on; for comparisons. On by default.
pub fn set_own_kernel(on: bool) {
    OWN_KERNEL.store(on, Ordering::Relaxed);
}

/// Whether [`matmul`] uses its own AVX-512 kernel: on, and the CPU has AVX-512F.
#[inline]
pub fn own_kernel() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        OWN_KERNEL.load(Ordering::Relaxed) && std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `dst (cols×rows) = srcᵀ` for `src` row-major `rows×cols`.
pub fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
    for (r, row) in src.chunks_exact(cols).enumerate() {
        for (c, v) in row.iter().enumerate() {
            dst[c * rows + r] = *v;
        }
    }
}

/// The AVX-512 product kernel: `dst = [dst +] op(a)·b` with `b` row-major k×n, n a multiple of
/// 16. Tiles of 6 rows × 64 columns of `dst` live in 24 registers while k runs; op(a) is read
/// in place at any strides (so op(a) = aᵀ costs nothing) and b's rows are streamed, so
/// nothing is packed. k runs in blocks of [`k_block`] so that a block of both operands stays
/// in L2 across the tiles. Each element is the sum over k in order, block by block, whatever m
/// is: a row's result does not depend on the other rows.
#[cfg(target_arch = "x86_64")]
mod kernel {
    use std::arch::x86_64::*;

    /// Rows of a chunk: eight tiles.
    const MC: usize = 48;

    /// # Safety
    /// AVX-512F present; `a` spans op(a) m×k at (ars, acs), `b` k×n row-major, `dst` m×n.
    #[target_feature(enable = "avx512f")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn gemm(
        dst: *mut f32,
        m: usize,
        n: usize,
        k: usize,
        a: *const f32,
        ars: usize,
        acs: usize,
        b: *const f32,
        accumulate: bool,
    ) {
        let mut p0 = 0;
        while p0 < k {
            let kc = super::k_block(k).min(k - p0);
            let add = accumulate || p0 > 0;
            // rows in chunks of MC, so that a chunk of op(a) stays in L1 while every column
            // panel of b's block (in L2) passes over it
            let mut c0 = 0;
            while c0 < m {
                let c1 = (c0 + MC).min(m);
                let mut j0 = 0;
                while j0 < n {
                    let nv = ((n - j0) / 16).min(4);
                    let mut i0 = c0;
                    while i0 < c1 {
                        let mr = (c1 - i0).min(6);
                        let args = (
                            kc,
                            a.add(i0 * ars + p0 * acs),
                            ars,
                            acs,
                            b.add(p0 * n + j0),
                            n,
                            dst.add(i0 * n + j0),
                            add,
                        );
                        dispatch(mr, nv, args);
                        i0 += mr;
                    }
                    j0 += 16 * nv;
                }
                c0 = c1;
            }
            p0 += kc;
        }
    }

    type Args = (
        usize,
        *const f32,
        usize,
        usize,
        *const f32,
        usize,
        *mut f32,
        bool,
    );

    #[target_feature(enable = "avx512f")]
    unsafe fn dispatch(mr: usize, nv: usize, x: Args) {
        macro_rules! go {
            ($($m:literal),*) => {
                match (mr, nv) {
                    $(
                        ($m, 4) => tile::<$m, 4>(x),
                        ($m, 3) => tile::<$m, 3>(x),
                        ($m, 2) => tile::<$m, 2>(x),
                        ($m, _) => tile::<$m, 1>(x),
                    )*
                    _ => unreachable!("tile rows are 1..=6"),
                }
            };
        }
        go!(6, 5, 4, 3, 2, 1)
    }

    /// One MR × 16·NV tile of dst over kc steps of k.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn tile<const MR: usize, const NV: usize>(x: Args) {
        let (kc, a, ars, acs, b, brs, c, add) = x;
        let mut acc = [[_mm512_setzero_ps(); NV]; MR];
        for p in 0..kc {
            let bp = b.add(p * brs);
            let mut bv = [_mm512_setzero_ps(); NV];
            for (v, r) in bv.iter_mut().enumerate() {
                *r = _mm512_loadu_ps(bp.add(16 * v));
            }
            let ap = a.add(p * acs);
            for (i, row) in acc.iter_mut().enumerate() {
                let av = _mm512_set1_ps(*ap.add(i * ars));
                for (r, bb) in row.iter_mut().zip(&bv) {
                    *r = _mm512_fmadd_ps(av, *bb, *r);
                }
            }
        }
        // c's row stride is b's: both are n
        for (i, row) in acc.iter().enumerate() {
            for (v, r) in row.iter().enumerate() {
                let cp = c.add(i * brs + 16 * v);
                let out = if add {
                    _mm512_add_ps(_mm512_loadu_ps(cp), *r)
                } else {
                    *r
                };
                _mm512_storeu_ps(cp, out);
            }
        }
    }
}

/// Runs `f` compiled for the widest vector instructions this CPU has (AVX-512, else AVX2 with
/// FMA, on x86-64), so that the element-wise loops it inlines vectorise at that width instead of
/// the 128-bit SSE of the default target; `f` as it is elsewhere. The results are the same
/// either way: no fused multiply-adds or reordered sums are introduced, only wider registers.
#[inline(always)]
pub fn simd<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU has the features the function is compiled for (checked above).
            return unsafe { with_avx512(f) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: as above.
            return unsafe { with_avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Adds `bias` (length n) to every row of `x` (rows × n).
#[inline(always)]
pub fn add_bias(x: &mut [f32], bias: &[f32]) {
    let n = bias.len();
    for row in x.chunks_exact_mut(n) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v += b;
        }
    }
}

/// Adds the column sums of `x` (rows × n) into `out` (length n).
#[inline(always)]
pub fn add_col_sums(out: &mut [f32], x: &[f32]) {
    let n = out.len();
    for row in x.chunks_exact(n) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// `x = max(x + bias, 0)` row by row, in one pass.
#[inline(always)]
pub fn add_bias_relu(x: &mut [f32], bias: &[f32]) {
    let n = bias.len();
    for row in x.chunks_exact_mut(n) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v = (*v + b).max(0.0);
        }
    }
}

/// [`relu_backward`] and [`add_col_sums`] of the result in one pass: zeroes `grad` (rows × n)
/// where the ReLU output was zero and adds its column sums into `sums` (length n).
#[inline(always)]
pub fn relu_backward_col_sums(grad: &mut [f32], out: &[f32], sums: &mut [f32]) {
    let n = sums.len();
    for (row, orow) in grad.chunks_exact_mut(n).zip(out.chunks_exact(n)) {
        for ((g, o), s) in row.iter_mut().zip(orow).zip(sums.iter_mut()) {
            *g = if *o > 0.0 { *g } else { 0.0 };
            *s += *g;
        }
    }
}

/// In-place ReLU.
#[inline(always)]
pub fn relu(x: &mut [f32]) {
    for v in x.iter_mut() {
        *v = v.max(0.0);
    }
}

/// Zeroes the gradient where the ReLU output was zero (a select, so that it vectorises).
#[inline(always)]
pub fn relu_backward(grad: &mut [f32], out: &[f32]) {
    for (g, o) in grad.iter_mut().zip(out) {
        *g = if *o > 0.0 { *g } else { 0.0 };
    }
}

/// tanh by a [13/6] rational minimax approximation on [-7.9, 7.9] (saturated outside):
/// branch-free, so that loops over it vectorise; absolute error below 5e-7.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 - 8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    let mut q = 1.198_258_4e-6f32;
    q = q * x2 + 1.185_347_1e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    x * p / q
}

/// The logistic function through [`tanh`]: σ(x) = (1 + tanh(x/2)) / 2.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: &[f32], a_t: bool, b: &[f32], b_t: bool) -> Vec<f32> {
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0;
                for p in 0..k {
                    let av = if a_t { a[p * m + i] } else { a[i * k + p] };
                    let bv = if b_t { b[j * k + p] } else { b[p * n + j] };
                    s += av * bv;
                }
                out[i * n + j] = s;
            }
        }
        out
    }

    #[test]
    fn fast_tanh_and_sigmoid_are_accurate() {
        let mut worst = (0.0f64, 0.0f64);
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let t = (tanh(x) as f64 - (x as f64).tanh()).abs();
            let s = (sigmoid(x) as f64 - 1.0 / (1.0 + (-(x as f64)).exp())).abs();
            worst = (worst.0.max(t), worst.1.max(s));
        }
        assert!(worst.0 < 5e-7 && worst.1 < 5e-7, "{worst:?}");
        assert_eq!(tanh(100.0), tanh(8.0));
        assert!(tanh(-100.0) < -0.999_999 && sigmoid(-100.0) < 1e-6);
        assert_eq!(tanh(0.0), 0.0);
    }

    #[test]
    fn transpose_moves_every_element() {
        let src: Vec<f32> = (0..6).map(|i| i as f32).collect();
        let mut dst = vec![0.0; 6];
        transpose(&src, 2, 3, &mut dst);
        assert_eq!(dst, [0.0, 3.0, 1.0, 4.0, 2.0, 5.0]);
    }

    #[test]
    fn fused_passes_match_the_separate_ones() {
        let x: Vec<f32> = (0..24).map(|i| (i as f32 * 0.9).sin()).collect();
        let bias = [0.1f32, -0.2, 0.3, -0.05];
        let (mut a, mut b) = (x.clone(), x.clone());
        add_bias(&mut a, &bias);
        relu(&mut a);
        add_bias_relu(&mut b, &bias);
        assert_eq!(a, b);
        let grad: Vec<f32> = (0..24).map(|i| (i as f32 * 0.4).cos()).collect();
        let (mut g1, mut g2) = (grad.clone(), grad);
        let (mut s1, mut s2) = (vec![1.0f32; 4], vec![1.0f32; 4]);
        relu_backward(&mut g1, &a);
        add_col_sums(&mut s1, &g1);
        relu_backward_col_sums(&mut g2, &a, &mut s2);
        assert_eq!((g1, s1), (g2, s2));
    }

    #[test]
    fn own_kernel_matches_naive_on_every_tile_shape() {
        if !own_kernel() {
            eprintln!("no AVX-512 here: the kernel is not used");
            return;
        }
        // rows 1..=13 cover every tile height and remainder; columns 16..=80 every tile width;
        // k = 700 runs over three k blocks
        for (m, n, k) in [
            (13, 80, 7),
            (6, 64, 700),
            (1, 16, 3),
            (11, 48, 513),
            (5, 32, 1),
        ] {
            let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.71).cos()).collect();
            for a_t in [false, true] {
                for acc in [false, true] {
                    let mut dst = vec![1.0; m * n];
                    matmul(&mut dst, m, n, k, &a, a_t, &b, false, acc);
                    let want = naive(m, n, k, &a, a_t, &b, false);
                    for (d, w) in dst.iter().zip(&want) {
                        let w = if acc { w + 1.0 } else { *w };
                        assert!(
                            (d - w).abs() < 1e-4 * (1.0 + w.abs()),
                            "{m}×{n}×{k}: {d} vs {w}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn strided_lhs_matches_naive_on_both_paths() {
        // op(a) = the first 4 of 9 columns of a 5×9 matrix, and its transpose; 7 columns go to
        // the `gemm` crate, 16 to the own kernel (where there is one)
        let (m, k, width) = (5, 4, 9);
        let wide: Vec<f32> = (0..m * width).map(|i| (i as f32 * 0.53).sin()).collect();
        let narrow: Vec<f32> = (0..m * k).map(|i| wide[(i / k) * width + i % k]).collect();
        for n in [7, 16] {
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.31).cos()).collect();
            let mut dst = vec![0.0; m * n];
            matmul_strided(&mut dst, m, n, k, &wide, width, 1, &b, false, false);
            let want = naive(m, n, k, &narrow, false, &b, false);
            for (d, w) in dst.iter().zip(&want) {
                assert!((d - w).abs() < 1e-5, "n = {n}");
            }
            // aᵀ: op(a) is k×m with element (i, p) at wide[p*width + i]
            let b2: Vec<f32> = (0..m * n).map(|i| (i as f32 * 0.17).cos()).collect();
            let mut dst2 = vec![0.0; k * n];
            matmul_strided(&mut dst2, k, n, m, &wide, 1, width, &b2, false, false);
            let want2 = naive(k, n, m, &narrow, true, &b2, false);
            for (d, w) in dst2.iter().zip(&want2) {
                assert!((d - w).abs() < 1e-5, "n = {n}, transposed");
            }
        }
    }

    #[test]
    fn own_kernel_gives_each_row_the_same_sums_whatever_the_row_count() {
        // the blocked forward pass relies on it: a row's result may not depend on m
        let (n, k) = (48, 600);
        let a: Vec<f32> = (0..20 * k).map(|i| (i as f32 * 0.13).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.29).cos()).collect();
        let mut all = vec![0.0; 20 * n];
        matmul(&mut all, 20, n, k, &a, false, &b, false, false);
        for r in 0..20 {
            let mut one = vec![0.0; n];
            matmul(&mut one, 1, n, k, &a[r * k..], false, &b, false, false);
            if own_kernel() {
                assert_eq!(one, all[r * n..(r + 1) * n]);
            } else {
                // no AVX-512 here: the gemm crate's sums may group k differently by m
                for (x, y) in one.iter().zip(&all[r * n..(r + 1) * n]) {
                    assert!((x - y).abs() < 1e-4 * (1.0 + x.abs()), "{x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn matmul_matches_naive_in_all_transpositions() {
        let (m, n, k) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.71).cos()).collect();
        for a_t in [false, true] {
            for b_t in [false, true] {
                let mut dst = vec![1.0; m * n];
                matmul(&mut dst, m, n, k, &a, a_t, &b, b_t, true);
                let want = naive(m, n, k, &a, a_t, &b, b_t);
                for (d, w) in dst.iter().zip(&want) {
                    assert!((d - (w + 1.0)).abs() < 1e-5);
                }
            }
        }
    }
}
