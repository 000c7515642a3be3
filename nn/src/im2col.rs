//! The three products of a one-group 2-D convolution on `f32` slices in NCHW layout, each
//! one matrix product (`gemm`, the kernel burn's `flex` uses) per tile of output rows over
//! an im2col matrix `col[(ci, kh, kw), P]` (P: output positions of the tile):
//!
//! - [`forward`]: `Y[co, P] = W[co, (ci, kh, kw)] · col`;
//! - [`input_grad`]: for stride 1 the forward product of `dY` with the flipped kernel;
//!   otherwise `dcol = Wᵀ · dY[co, P]`, each row of `dcol` added back under its kernel tap
//!   (col2im);
//! - [`weight_grad`]: `dW[co, (ci, kh, kw)] += dY[co, P] · colᵀ`.
//!
//! A 1×1, stride-1, unpadded convolution skips im2col (the input is its own matrix).
//! Batch items run in parallel, each with single-threaded products (small layers leave a
//! threaded `gemm` idle on one core); a single item threads `gemm` instead. Every output
//! element is summed in one fixed order (tiles in sequence; `gemm` splits only the output
//! between threads; col2im runs one thread per input channel; the weight gradient adds the
//! items' partial sums in item order), so results do not depend on the thread count.

use rayon::prelude::*;

/// Kernel size, stride, padding (before) and dilation of a 2-D convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Geometry {
    /// Kernel height and width.
    pub kernel: [usize; 2],
    /// Stride along height and width.
    pub stride: [usize; 2],
    /// Zero padding before the first row and column (after: whatever the output size implies).
    pub pad: [usize; 2],
    /// Spacing of kernel taps.
    pub dilation: [usize; 2],
}

impl Geometry {
    fn taps(&self) -> usize {
        self.kernel[0] * self.kernel[1]
    }

    /// Whether the im2col matrix is the input itself.
    fn is_pointwise(&self) -> bool {
        self.kernel == [1, 1] && self.stride == [1, 1] && self.pad == [0, 0]
    }

    /// Output rows of each tile: the im2col tile holds about [`TILE_FLOATS`] floats.
    fn tile_rows(&self, ci: usize, [oh, ow]: [usize; 2]) -> usize {
        (TILE_FLOATS / (ci * self.taps() * ow).max(1)).clamp(1, oh.max(1))
    }
}

/// Floats of im2col matrix per tile (8 MiB): big enough for an efficient product, small
/// enough not to add much to a large layer's memory.
const TILE_FLOATS: usize = 1 << 21;

/// `dst = (accumulate ? dst : 0) + lhs · rhs` for row-major-addressed operands:
/// `lhs` is `m × k` with strides (`lhs_rs`, `lhs_cs`), `rhs` is `k × n` with (`rhs_rs`,
/// `rhs_cs`), `dst` is `m × n` with row stride `dst_rs` and unit column stride.
#[allow(clippy::too_many_arguments)]
fn matmul(
    [m, n, k]: [usize; 3],
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: &[f32],
    [lhs_rs, lhs_cs]: [usize; 2],
    rhs: &[f32],
    [rhs_rs, rhs_cs]: [usize; 2],
    threads: gemm::Parallelism,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, rows: usize, cols: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(last(dst_rs, 1, m, n) < dst.len(), "matmul: destination too small");
    if k > 0 {
        assert!(last(lhs_rs, lhs_cs, m, k) < lhs.len(), "matmul: left operand too small");
        assert!(last(rhs_rs, rhs_cs, k, n) < rhs.len(), "matmul: right operand too small");
    }
    // SAFETY: the asserts above keep every element gemm reads or writes inside the slices;
    // `dst` is borrowed mutably, so nothing else aliases it.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            dst_rs as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            threads,
        );
    }
}

/// Output columns `lo..hi` whose tap at offset `off` (input column `ox·s + off`) lands
/// inside a row of `w` pixels, clipped to `ow`.
fn valid_columns(off: isize, s: usize, w: usize, ow: usize) -> (usize, usize) {
    let lo = if off >= 0 { 0 } else { ((-off) as usize).div_ceil(s) };
    let hi = if (w as isize) <= off { 0 } else { ((w as isize - off) as usize).div_ceil(s).min(ow) };
    (lo.min(hi), hi)
}

/// The input row under tap row `ki` for output row `oy`, if inside the image.
fn input_row(oy: usize, ki: usize, h: usize, g: &Geometry) -> Option<usize> {
    let iy = (oy * g.stride[0] + ki * g.dilation[0]) as isize - g.pad[0] as isize;
    (0..h as isize).contains(&iy).then_some(iy as usize)
}

/// Fills the im2col tile for output rows `r0..r1` of batch item `x` (`[ci, h, w]`):
/// row `(c, tap)` holds the input under that tap at every output position (0 in padding).
fn im2col(col: &mut [f32], x: &[f32], [ci, h, w]: [usize; 3], [r0, r1]: [usize; 2], ow: usize, g: &Geometry) {
    let t = (r1 - r0) * ow;
    let taps = g.taps();
    col[..ci * taps * t].par_chunks_mut(t).enumerate().for_each(|(row, dst)| {
        let (c, tap) = (row / taps, row % taps);
        let (ki, kj) = (tap / g.kernel[1], tap % g.kernel[1]);
        let plane = &x[c * h * w..][..h * w];
        let off = (kj * g.dilation[1]) as isize - g.pad[1] as isize;
        let (lo, hi) = valid_columns(off, g.stride[1], w, ow);
        for (i, oy) in (r0..r1).enumerate() {
            let out = &mut dst[i * ow..(i + 1) * ow];
            let Some(iy) = input_row(oy, ki, h, g).filter(|_| lo < hi) else {
                out.fill(0.0);
                continue;
            };
            let src = &plane[iy * w..][..w];
            out[..lo].fill(0.0);
            out[hi..].fill(0.0);
            if g.stride[1] == 1 {
                let start = (lo as isize + off) as usize;
                out[lo..hi].copy_from_slice(&src[start..start + (hi - lo)]);
            } else {
                for (ox, o) in out.iter_mut().enumerate().take(hi).skip(lo) {
                    *o = src[(ox as isize * g.stride[1] as isize + off) as usize];
                }
            }
        }
    });
}

/// Adds the im2col-shaped gradient `dcol` of output rows `r0..r1` back onto the input
/// gradient `dx` (`[ci, h, w]`), one thread per input channel, taps in order.
fn col2im(dx: &mut [f32], dcol: &[f32], [h, w]: [usize; 2], [r0, r1]: [usize; 2], ow: usize, g: &Geometry) {
    let t = (r1 - r0) * ow;
    let taps = g.taps();
    dx.par_chunks_mut(h * w).enumerate().for_each(|(c, plane)| {
        for tap in 0..taps {
            let (ki, kj) = (tap / g.kernel[1], tap % g.kernel[1]);
            let src = &dcol[(c * taps + tap) * t..][..t];
            let off = (kj * g.dilation[1]) as isize - g.pad[1] as isize;
            let (lo, hi) = valid_columns(off, g.stride[1], w, ow);
            if lo >= hi {
                continue;
            }
            for (i, oy) in (r0..r1).enumerate() {
                let Some(iy) = input_row(oy, ki, h, g) else { continue };
                let row = &mut plane[iy * w..][..w];
                let vals = &src[i * ow..(i + 1) * ow];
                for ox in lo..hi {
                    row[(ox as isize * g.stride[1] as isize + off) as usize] += vals[ox];
                }
            }
        }
    });
}

/// Runs `item(b, out_b)` for every batch item `b` and its `len` floats of `out`: items in
/// parallel with single-threaded products when there are several (small layers leave
/// `gemm`'s own threads idle), else one item with `gemm` threaded. Items write disjoint
/// outputs, so the results do not depend on the schedule.
fn per_item(out: &mut [f32], len: usize, item: impl Fn(usize, &mut [f32], gemm::Parallelism) + Sync) {
    let n = out.len() / len.max(1);
    if n > 1 && rayon::current_num_threads() > 1 {
        out.par_chunks_mut(len).enumerate().for_each(|(b, o)| item(b, o, gemm::Parallelism::None));
    } else {
        out.chunks_mut(len.max(1)).enumerate().for_each(|(b, o)| item(b, o, gemm::Parallelism::Rayon(0)));
    }
}

/// The convolution `[n, co, oh, ow]` of `x` (`[n, ci, h, w]`) with `weight`
/// (`[co, ci, kh, kw]`).
pub fn forward(
    x: &[f32],
    [n, ci, h, w]: [usize; 4],
    weight: &[f32],
    co: usize,
    [oh, ow]: [usize; 2],
    g: &Geometry,
) -> Vec<f32> {
    let col_len = ci * g.taps();
    let p = oh * ow;
    let mut y = vec![0.0f32; n * co * p];
    if p == 0 || co == 0 {
        return y;
    }
    let rows = g.tile_rows(ci, [oh, ow]);
    per_item(&mut y, co * p, |b, yb, threads| {
        let xb = &x[b * ci * h * w..][..ci * h * w];
        if g.is_pointwise() {
            return matmul([co, p, ci], yb, p, false, weight, [ci, 1], xb, [p, 1], threads);
        }
        let mut col = vec![0.0f32; col_len * rows * ow];
        for r0 in (0..oh).step_by(rows) {
            let r1 = (r0 + rows).min(oh);
            let t = (r1 - r0) * ow;
            im2col(&mut col, xb, [ci, h, w], [r0, r1], ow, g);
            matmul([co, t, col_len], &mut yb[r0 * ow..], p, false, weight, [col_len, 1], &col, [t, 1], threads);
        }
    });
    y
}

/// The gradient `[n, ci, h, w]` of a convolution's input given its output gradient `dy`
/// (`[n, co, oh, ow]`) and `weight` (`[co, ci, kh, kw]`).
pub fn input_grad(
    dy: &[f32],
    [n, co, oh, ow]: [usize; 4],
    weight: &[f32],
    [ci, h, w]: [usize; 3],
    g: &Geometry,
) -> Vec<f32> {
    let col_len = ci * g.taps();
    let p = oh * ow;
    let mut dx = vec![0.0f32; n * ci * h * w];
    if p == 0 || ci == 0 {
        return dx;
    }
    if !(g.is_pointwise() && [h, w] == [oh, ow]) {
        if let Some((flipped, fg)) = as_forward(weight, [co, ci], g) {
            return forward(dy, [n, co, oh, ow], &flipped, ci, [h, w], &fg);
        }
    }
    let rows = g.tile_rows(ci, [oh, ow]);
    per_item(&mut dx, ci * h * w, |b, dxb, threads| {
        let dyb = &dy[b * co * p..][..co * p];
        if g.is_pointwise() && [h, w] == [oh, ow] {
            return matmul([ci, p, co], dxb, p, false, weight, [1, ci], dyb, [p, 1], threads);
        }
        let mut dcol = vec![0.0f32; col_len * rows * ow];
        for r0 in (0..oh).step_by(rows) {
            let r1 = (r0 + rows).min(oh);
            let t = (r1 - r0) * ow;
            matmul([col_len, t, co], &mut dcol, t, false, weight, [1, col_len], &dyb[r0 * ow..], [p, 1], threads);
            col2im(dxb, &dcol, [h, w], [r0, r1], ow, g);
        }
    });
    dx
}

/// A stride-1 convolution's input gradient is itself a convolution (of the output
/// gradient, with the kernel flipped and its channel axes exchanged, padded by the kernel's
/// span less the original padding): that weight and geometry, when the padding allows.
fn as_forward(weight: &[f32], [co, ci]: [usize; 2], g: &Geometry) -> Option<(Vec<f32>, Geometry)> {
    let span = |d: usize| g.dilation[d] * (g.kernel[d] - 1);
    if g.stride != [1, 1] || g.pad[0] > span(0) || g.pad[1] > span(1) {
        return None;
    }
    let [kh, kw] = g.kernel;
    // In the flipped weight's order, so writes are sequential (a 512×512 layer has 2.4 M
    // entries); each (c, o) reads one kernel's contiguous taps.
    let taps = kh * kw;
    let mut flipped = vec![0.0f32; weight.len()];
    flipped.par_chunks_mut(co * taps).enumerate().for_each(|(c, dst)| {
        for (o, kernel) in dst.chunks_mut(taps).enumerate() {
            let src = &weight[(o * ci + c) * taps..][..taps];
            kernel.iter_mut().zip(src.iter().rev()).for_each(|(d, s)| *d = *s);
        }
    });
    Some((flipped, Geometry { pad: [span(0) - g.pad[0], span(1) - g.pad[1]], ..*g }))
}

/// The gradient `[co, ci, kh, kw]` of a convolution's weight given its input `x`
/// (`[n, ci, h, w]`) and output gradient `dy` (`[n, co, oh, ow]`): one partial sum per
/// batch item (in parallel), added in item order.
pub fn weight_grad(
    x: &[f32],
    [n, ci, h, w]: [usize; 4],
    dy: &[f32],
    [ny, co, oh, ow]: [usize; 4],
    g: &Geometry,
) -> Vec<f32> {
    assert_eq!(n, ny, "weight_grad: input and output gradient batch sizes differ");
    let col_len = ci * g.taps();
    let p = oh * ow;
    let len = co * col_len;
    let mut partial = vec![0.0f32; n * len];
    if p == 0 || len == 0 {
        return vec![0.0; len];
    }
    let rows = g.tile_rows(ci, [oh, ow]);
    per_item(&mut partial, len, |b, dw, threads| {
        let xb = &x[b * ci * h * w..][..ci * h * w];
        let dyb = &dy[b * co * p..][..co * p];
        if g.is_pointwise() && [h, w] == [oh, ow] {
            return matmul([co, ci, p], dw, ci, false, dyb, [p, 1], xb, [1, p], threads);
        }
        let mut col = vec![0.0f32; col_len * rows * ow];
        for r0 in (0..oh).step_by(rows) {
            let r1 = (r0 + rows).min(oh);
            let t = (r1 - r0) * ow;
            im2col(&mut col, xb, [ci, h, w], [r0, r1], ow, g);
            matmul([co, col_len, t], dw, col_len, r0 > 0, &dyb[r0 * ow..], [p, 1], &col, [1, t], threads);
        }
    });
    let (first, rest) = partial.split_at_mut(len);
    for item in rest.chunks(len) {
        first.iter_mut().zip(item).for_each(|(a, b)| *a += b);
    }
    partial.truncate(len);
    partial
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Output size of the convolution of an `h`×`w` input (padding `pad_end` after; 0 when
    /// the kernel does not fit).
    fn output_size([h, w]: [usize; 2], pad_end: [usize; 2], g: &Geometry) -> [usize; 2] {
        let size = |n: usize, d: usize| {
            let span = g.dilation[d] * (g.kernel[d] - 1) + 1;
            (n + g.pad[d] + pad_end[d]).checked_sub(span).map_or(0, |v| v / g.stride[d] + 1)
        };
        [size(h, 0), size(w, 1)]
    }

    /// Direct convolution, the definition.
    fn direct(x: &[f32], [n, ci, h, w]: [usize; 4], weight: &[f32], co: usize, g: &Geometry) -> (Vec<f32>, [usize; 2]) {
        let [oh, ow] = output_size([h, w], g.pad, g);
        let [kh, kw] = g.kernel;
        let mut y = vec![0.0f32; n * co * oh * ow];
        for b in 0..n {
            for o in 0..co {
                for oy in 0..oh {
                    for ox in 0..ow {
                        let mut s = 0.0;
                        for c in 0..ci {
                            for ki in 0..kh {
                                for kj in 0..kw {
                                    let iy = (oy * g.stride[0] + ki * g.dilation[0]) as isize - g.pad[0] as isize;
                                    let ix = (ox * g.stride[1] + kj * g.dilation[1]) as isize - g.pad[1] as isize;
                                    if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                                        s += x[((b * ci + c) * h + iy as usize) * w + ix as usize]
                                            * weight[((o * ci + c) * kh + ki) * kw + kj];
                                    }
                                }
                            }
                        }
                        y[((b * co + o) * oh + oy) * ow + ox] = s;
                    }
                }
            }
        }
        (y, [oh, ow])
    }

    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n).map(|i| (((i + seed) * 7919) % 997) as f32 / 498.0 - 1.0).collect()
    }

    fn close(a: &[f32], b: &[f32], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "{what}: worst difference {worst}");
    }

    /// Forward against the definition; input and weight gradients against the adjoint
    /// identities ⟨conv(x), r⟩ = ⟨x, input_grad(r)⟩ = ⟨W, weight_grad(x, r)⟩, checked
    /// entry by entry through unit vectors' worth of finite structure: the gradients are
    /// compared with the direct convolution's exact derivatives.
    #[test]
    fn products_match_the_definition() {
        let cases = [
            ([2, 3, 11, 9], 4, Geometry { kernel: [3, 3], stride: [1, 1], pad: [1, 1], dilation: [1, 1] }),
            ([1, 2, 12, 13], 3, Geometry { kernel: [7, 7], stride: [2, 2], pad: [3, 3], dilation: [1, 1] }),
            ([2, 4, 9, 10], 2, Geometry { kernel: [3, 3], stride: [2, 2], pad: [1, 1], dilation: [2, 2] }),
            ([2, 5, 6, 7], 3, Geometry { kernel: [1, 1], stride: [1, 1], pad: [0, 0], dilation: [1, 1] }),
            ([1, 3, 8, 8], 2, Geometry { kernel: [1, 1], stride: [2, 2], pad: [0, 0], dilation: [1, 1] }),
            ([1, 2, 5, 4], 2, Geometry { kernel: [3, 2], stride: [1, 2], pad: [0, 1], dilation: [1, 1] }),
        ];
        for (shape, co, g) in cases {
            let [n, ci, h, w] = shape;
            let x = values(n * ci * h * w, 1);
            let weight = values(co * ci * g.taps(), 5);
            let (want, [oh, ow]) = direct(&x, shape, &weight, co, &g);
            close(&forward(&x, shape, &weight, co, [oh, ow], &g), &want, &format!("forward {g:?}"));
            let r = values(n * co * oh * ow, 11);
            // d⟨conv(x), r⟩/dx[i] = conv of the i-th unit input with r; likewise for W.
            let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f32>();
            let gx: Vec<f32> = (0..x.len())
                .map(|i| {
                    let mut e = vec![0.0; x.len()];
                    e[i] = 1.0;
                    dot(&direct(&e, shape, &weight, co, &g).0, &r)
                })
                .collect();
            let gw: Vec<f32> = (0..weight.len())
                .map(|i| {
                    let mut e = vec![0.0; weight.len()];
                    e[i] = 1.0;
                    dot(&direct(&x, shape, &e, co, &g).0, &r)
                })
                .collect();
            close(&input_grad(&r, [n, co, oh, ow], &weight, [ci, h, w], &g), &gx, &format!("input grad {g:?}"));
            close(&weight_grad(&x, shape, &r, [n, co, oh, ow], &g), &gw, &format!("weight grad {g:?}"));
        }
    }

    #[test]
    fn results_ignore_the_thread_count() {
        let g = Geometry { kernel: [3, 3], stride: [1, 1], pad: [1, 1], dilation: [1, 1] };
        let shape = [2, 16, 30, 27];
        let x = values(2 * 16 * 30 * 27, 2);
        let weight = values(24 * 16 * 9, 3);
        let dy = values(2 * 24 * 30 * 27, 4);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
            pool.install(|| {
                (
                    forward(&x, shape, &weight, 24, [30, 27], &g),
                    input_grad(&dy, [2, 24, 30, 27], &weight, [16, 30, 27], &g),
                    weight_grad(&x, shape, &dy, [2, 24, 30, 27], &g),
                )
            })
        };
        assert_eq!(run(1), run(3));
    }
}
