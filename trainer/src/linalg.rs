//! Dense row-major matrix products over the `gemm` crate (AVX-512 kernels where the CPU has
//! them). The one place with `unsafe`: every call checks the slice lengths first.
#![allow(unsafe_code)]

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
    assert!(dst.len() >= m * n, "dst too small");
    assert!(a.len() >= m * k, "lhs too small");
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
    // element (i, j) of op(a) lives at i*rs + j*cs
    let (a_rs, a_cs) = if a_t {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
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
            a_cs,
            a_rs,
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
