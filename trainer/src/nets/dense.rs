//! Dense layers over a flat parameter vector, and the one-hot input shortcut.

use crate::nets::linalg::{add_bias, add_col_sums, k_block, matmul, matmul_strided, simd};

/// A dense layer's place in the flat parameter vector: weight `(inp, out)` row-major, then bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dense {
    pub(crate) w: usize,
    pub(crate) b: usize,
    pub(crate) inp: usize,
    pub(crate) out: usize,
}

/// Places dense layers one after another in a flat parameter vector.
#[derive(Debug, Default)]
pub(crate) struct Packer {
    pub(crate) len: usize,
}

impl Packer {
    /// The next layer, `inp → out`.
    pub(crate) fn dense(&mut self, inp: usize, out: usize) -> Dense {
        let d = Dense {
            w: self.len,
            b: self.len + inp * out,
            inp,
            out,
        };
        self.len += inp * out + out;
        d
    }
}

impl Dense {
    pub(crate) fn w<'a>(&self, p: &'a [f32]) -> &'a [f32] {
        &p[self.w..self.w + self.inp * self.out]
    }
    pub(crate) fn b<'a>(&self, p: &'a [f32]) -> &'a [f32] {
        &p[self.b..self.b + self.out]
    }

    /// `y = x·W + b` for `rows` rows.
    pub(crate) fn forward(&self, p: &[f32], x: &[f32], rows: usize, y: &mut [f32]) {
        self.forward_nobias(p, x, rows, y);
        add_bias(&mut y[..rows * self.out], self.b(p));
    }

    /// `y = x·W` (the bias is left to the caller's next pass over `y`).
    #[inline(always)]
    pub(crate) fn forward_nobias(&self, p: &[f32], x: &[f32], rows: usize, y: &mut [f32]) {
        matmul(
            y,
            rows,
            self.out,
            self.inp,
            x,
            false,
            self.w(p),
            false,
            false,
        );
    }

    /// [`forward_nobias`](Self::forward_nobias) for inputs whose last `tail` columns are a
    /// one-hot, `hot[row]` (see [`one_hot_tail`]): a product over the other columns plus the hot
    /// column's weight row. The same sums in the same order as the full product's (its hot
    /// term is exactly the weight, the zero terms add nothing), without their multiplies.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forward_one_hot(
        &self,
        p: &[f32],
        x: &[f32],
        rows: usize,
        tail: usize,
        hot: &[u32],
        y: &mut [f32],
    ) {
        let (k, out) = (self.inp - tail, self.out);
        let w = self.w(p);
        matmul_strided(y, rows, out, k, x, self.inp, 1, w, false, false);
        simd(
            #[inline(always)]
            || {
                for (yr, &h) in y.chunks_exact_mut(out).zip(&hot[..rows]) {
                    if h != NOT_HOT {
                        let wr = &w[(k + h as usize) * out..][..out];
                        for (a, b) in yr.iter_mut().zip(wr) {
                            *a += b;
                        }
                    }
                }
            },
        );
    }

    /// dW of [`forward_one_hot`](Self::forward_one_hot), accumulated into `g`: a product for
    /// the other columns' rows of W, and each row's dy added to its hot column's row, summed in
    /// blocks of [`k_block`] rows as the full product sums them.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward_one_hot_weights(
        &self,
        g: &mut [f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        tail: usize,
        hot: &[u32],
    ) {
        let (k, out) = (self.inp - tail, self.out);
        let gw = &mut g[self.w..self.w + self.inp * out];
        matmul_strided(gw, k, out, rows, x, 1, self.inp, dy, false, true);
        let mut block = vec![0.0f32; tail * out];
        simd(
            #[inline(always)]
            || {
                let kb = k_block(rows);
                for (r0, hb) in hot[..rows].chunks(kb).enumerate() {
                    block.fill(0.0);
                    for (i, &h) in hb.iter().enumerate() {
                        if h != NOT_HOT {
                            let d = &dy[(r0 * kb + i) * out..][..out];
                            for (a, b) in block[h as usize * out..][..out].iter_mut().zip(d) {
                                *a += b;
                            }
                        }
                    }
                    for (a, b) in gw[k * out..].iter_mut().zip(&block) {
                        *a += b;
                    }
                }
            },
        );
    }

    /// Accumulates dW, db into `g`; writes dx when asked.
    pub(crate) fn backward(
        &self,
        p: &[f32],
        g: &mut [f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        dx: Option<&mut [f32]>,
    ) {
        add_col_sums(&mut g[self.b..self.b + self.out], &dy[..rows * self.out]);
        self.backward_nobias(p, g, x, dy, rows, dx);
    }

    /// Accumulates dW into `g` and writes dx when asked; db is left to the caller.
    #[inline(always)]
    pub(crate) fn backward_nobias(
        &self,
        p: &[f32],
        g: &mut [f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        dx: Option<&mut [f32]>,
    ) {
        matmul(
            &mut g[self.w..self.w + self.inp * self.out],
            self.inp,
            self.out,
            rows,
            x,
            true,
            dy,
            false,
            true,
        );
        if let Some(dx) = dx {
            matmul(
                dx,
                rows,
                self.inp,
                self.out,
                dy,
                false,
                self.w(p),
                true,
                false,
            );
        }
    }
}

/// `hot` entry of a row whose one-hot part is all zero.
pub(crate) const NOT_HOT: u32 = u32::MAX;

/// Whether the last `tail` of the `width` columns of each of `rows` rows of `x` are a one-hot
/// or all zero (the agents' last action, none at a window's first step); if so `hot` gets each
/// row's hot column ([`NOT_HOT`] for none).
pub(crate) fn one_hot_tail(
    x: &[f32],
    rows: usize,
    width: usize,
    tail: usize,
    hot: &mut Vec<u32>,
) -> bool {
    hot.clear();
    if tail == 0 || tail > width {
        return false;
    }
    for row in x[..rows * width].chunks_exact(width) {
        let mut h = NOT_HOT;
        for (j, &v) in row[width - tail..].iter().enumerate() {
            if v == 0.0 {
                continue;
            }
            if v != 1.0 || h != NOT_HOT {
                return false;
            }
            h = j as u32;
        }
        hot.push(h);
    }
    true
}
