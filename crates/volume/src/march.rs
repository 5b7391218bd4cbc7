//! The march: emission–absorption along one ray segment through a [`Medium`].
//!
//! # What it integrates
//!
//! Along the ray, the transfer function gives each point a colour `c(t)` and an extinction
//! `σ(t)` per world unit ([`crate::tf`]). The segment `[t0, t1]` transmits
//! `T = exp(−∫ σ dt)` and emits `C = ∫ T(t) σ(t) c(t) dt` (premultiplied: `C` is what the
//! segment adds to a pixel whose transmittance before it is 1; the renderers weight it by the
//! transmittance in front and multiply theirs by `T`).
//!
//! # How
//!
//! The segment is first clipped exactly to the volume's box (`[−½, n − ½]³` in index space, the
//! slab test on the ray mapped to index space: the affine keeps `t`) and to `[t0, t1]`, so a
//! march that stops at a surface ends exactly there. The clipped length `L` is cut into
//! `N = ⌈L / step⌉` equal steps `Δ = L / N` (so the steps tile the segment exactly), and step `k`
//! takes the sample at `t = a + (k + u) Δ`, `u` the caller's jitter in `[0, 1)` (a new one per
//! pixel sample, so progressive frames average the sampling positions away). Each step is
//! taken as constant: `C += T (1 − e^{−σΔ}) c`, `T *= e^{−σΔ}`. For a homogeneous medium this is
//! exact (`T = e^{−σL}` for any step); elsewhere it is a midpoint-style quadrature whose error
//! averages out over the jitter.
//!
//! Empty space is skipped through the min/max grid ([`crate::cells`]): the march walks the cells
//! the segment crosses in order (a 3-D DDA in index space, one division per cell boundary) and
//! takes the samples of each run of consecutive occupied cells; the samples in a cell where the
//! transfer function is 0 over the cell's whole value range would each add exactly nothing, so
//! skipping them does not change the result (tested against the unskipped quadrature). Each run
//! takes one sample of margin at both ends, so a sample within rounding of a cell boundary is
//! taken rather than lost. The march stops once the transmittance in front of the segment times
//! its own falls below the caller's floor (the renderers' `T_MIN`).
//!
//! The sampler reads the stored type directly (the match on the voxel type is outside the loop,
//! and the loop is monomorphised per type and interpolation with the sampler inlined) and is the
//! same trilinear / nearest rule as `Volume::sample_trilinear` (clamped to the edge voxels inside
//! the box), in f32: one base index and seven constant corner offsets (`Lattice`). Where the
//! CPU has AVX2 (detected at run time) the samples of each run are taken eight at a time
//! (`lanes.rs`: gathered corners, the transfer function's extinction and `e^{−σΔ}` in one
//! register each) and composited in order; the result is the scalar loop's to the bit.

use gtubes_math::Vec3;

use crate::cells::CELL;
use crate::medium::{Interp, Medium};

/// What a renderer asks of one march.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarchQuery {
    /// Sampling offset in `[0, 1)` (a fraction of a step).
    pub jitter: f32,
    /// Transmittance in front of the segment.
    pub tr_in: f32,
    /// Stop once `tr_in · T` falls below this (the renderers' `T_MIN`).
    pub tr_floor: f32,
    /// Record in [`Span::t_depth`] the first sample where `tr_in · T` falls below this.
    pub depth_tr: f32,
    /// Transmittance only, at the coarser step of the options (shadow and AO rays).
    pub coarse: bool,
}

/// What a march of one segment gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Emitted light, premultiplied (module docs); zero for a coarse march.
    pub color: [f32; 3],
    /// Transmittance of the segment.
    pub transmittance: f32,
    /// First sample where `tr_in · T < depth_tr`, or +∞.
    pub t_depth: f32,
}

impl Span {
    /// Nothing there: no light, full transmittance.
    pub const EMPTY: Span = Span {
        color: [0.0; 3],
        transmittance: 1.0,
        t_depth: f32::INFINITY,
    };
}

/// `e^x` for `x ≤ 0` to 5·10⁻⁶ relative, 3·10⁻⁷ for |x| < 1 (0 below −87): `2^n · e^f` with `n` the nearest
/// integer to `x log₂e` (put in the exponent bits) and `|f| ≤ ln2 / 2` (degree-6 Taylor
/// polynomial). The march's one transcendental per sample, without a libm call.
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    if x.is_nan() || x < -87.0 {
        return 0.0;
    }
    let y = x * std::f32::consts::LOG2_E;
    // y ≤ 0: truncating y − ½ rounds to the nearest integer.
    let n = (y - 0.5) as i32;
    let f = (y - n as f32) * std::f32::consts::LN_2;
    let p = 1.0
        + f * (1.0
            + f * (0.5
                + f * (1.0 / 6.0 + f * (1.0 / 24.0 + f * (1.0 / 120.0 + f * (1.0 / 720.0))))));
    p * f32::from_bits(((n + 127) as u32) << 23)
}

/// A stored voxel type, read as f32 (and, on x86-64, by the eight-lane gathers of `lanes.rs`).
#[cfg(target_arch = "x86_64")]
pub(crate) trait Voxel: Copy + crate::lanes::Gather {
    fn f(self) -> f32;
}

/// A stored voxel type, read as f32.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) trait Voxel: Copy {
    fn f(self) -> f32;
}

macro_rules! voxel {
    ($($t:ty),*) => { $(impl Voxel for $t { #[inline(always)] fn f(self) -> f32 { self as f32 } })* };
}
voxel!(u8, i8, u16, i16, u32, i32, f32, f64);

/// The per-axis constants of the samplers, computed once per [`Medium`]: the clamp bound
/// `n − 1`, the largest lower corner `max(n − 2, 0)`, the stride of one index step (1, `nx`,
/// `nx·ny`) and the offset of the upper corner (the stride, 0 along an axis of one voxel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Lattice {
    pub(crate) hi: [f32; 3],
    pub(crate) imax: [u32; 3],
    pub(crate) stride: [usize; 3],
    pub(crate) up: [usize; 3],
}

impl Lattice {
    pub(crate) fn new(dims: [u32; 3]) -> Lattice {
        let stride = [1, dims[0] as usize, dims[0] as usize * dims[1] as usize];
        Lattice {
            hi: dims.map(|n| (n - 1) as f32),
            imax: dims.map(|n| n.saturating_sub(2)),
            stride,
            up: [0, 1, 2].map(|a| if dims[a] > 1 { stride[a] } else { 0 }),
        }
    }
}

/// The raw trilinear value at index `q`, clamped to the edge voxels: `q` is clamped to
/// `[0, n − 1]`, the lower corner is `min(⌊q⌋, n − 2)` and the weight `q − corner ∈ [0, 1]`
/// (at `q = n − 1` the weight 1 reads the last voxel, as a clamped upper corner would). One
/// base index and seven constant offsets: no per-corner clamping.
#[inline(always)]
pub(crate) fn trilinear<T: Voxel>(data: &[T], l: &Lattice, q: [f32; 3]) -> f32 {
    let mut base = 0usize;
    let mut f = [0.0f32; 3];
    for a in 0..3 {
        // max/min, not clamp: no check that the bounds are ordered (they are, by `new`).
        let x = q[a].max(0.0).min(l.hi[a]);
        let i = (x as u32).min(l.imax[a]);
        f[a] = x - i as f32;
        base += i as usize * l.stride[a];
    }
    let [ux, uy, uz] = l.up;
    let at = |o: usize| data[base + o].f();
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let c00 = lerp(at(0), at(ux), f[0]);
    let c10 = lerp(at(uy), at(uy + ux), f[0]);
    let c01 = lerp(at(uz), at(uz + ux), f[0]);
    let c11 = lerp(at(uz + uy), at(uz + uy + ux), f[0]);
    lerp(lerp(c00, c10, f[1]), lerp(c01, c11, f[1]), f[2])
}

/// The raw value of the voxel containing index `q` (clamped).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // three arrays indexed by the axis
fn nearest<T: Voxel>(data: &[T], l: &Lattice, q: [f32; 3]) -> f32 {
    let mut n = 0usize;
    for a in 0..3 {
        // (q + ½) ≥ 0 truncates to ⌊q + ½⌋; the bound n − 1 is `hi`.
        let i = ((q[a] + 0.5).max(0.0) as u32).min(l.hi[a] as u32);
        n += i as usize * l.stride[a];
    }
    data[n].f()
}

/// An interpolation rule, as a type: the march is monomorphised per rule and voxel type.
pub(crate) trait Sample<T: Voxel> {
    fn at(data: &[T], l: &Lattice, q: [f32; 3]) -> f32;
}

/// [`trilinear`].
pub(crate) struct Tri;
/// [`nearest`].
pub(crate) struct Near;

impl<T: Voxel> Sample<T> for Tri {
    #[inline(always)]
    fn at(data: &[T], l: &Lattice, q: [f32; 3]) -> f32 {
        trilinear(data, l, q)
    }
}

impl<T: Voxel> Sample<T> for Near {
    #[inline(always)]
    fn at(data: &[T], l: &Lattice, q: [f32; 3]) -> f32 {
        nearest(data, l, q)
    }
}

/// A sampling rule the march can run: on x86-64 also for eight lanes at once (`lanes.rs`).
#[cfg(target_arch = "x86_64")]
pub(crate) trait Rule<T: Voxel>: crate::lanes::LaneSample<T> {}
#[cfg(target_arch = "x86_64")]
impl<T: Voxel, S: crate::lanes::LaneSample<T>> Rule<T> for S {}
/// A sampling rule the march can run.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) trait Rule<T: Voxel>: Sample<T> {}
#[cfg(not(target_arch = "x86_64"))]
impl<T: Voxel, S: Sample<T>> Rule<T> for S {}

/// The constants of one march: index-space origin and direction, world direction, clipped
/// start, step and jitter.
#[derive(Clone, Copy)]
struct Seg {
    oi: [f32; 3],
    di: [f32; 3],
    d: Vec3,
    a: f32,
    dt: f32,
    u: f32,
}

/// What a march has accumulated so far.
struct Acc {
    tr: f32,
    c: Vec3,
    t_depth: f32,
    /// The transmittance floor was reached.
    done: bool,
}

impl Medium {
    /// The raw value at index `q` by the medium's interpolation (no box check).
    #[inline]
    pub(crate) fn raw_at(&self, q: [f32; 3]) -> f32 {
        with_voxels!(self.volume.voxels(), d => match self.opts.interp {
            Interp::Trilinear => trilinear(d, &self.lattice, q),
            Interp::Nearest => nearest(d, &self.lattice, q),
        })
    }

    /// The part of `[t0, t1]` of the ray `o + t d` inside the volume's box, in index space:
    /// `(index origin, index direction, a, b)`, or `None` when it is empty.
    #[inline]
    fn clip(&self, o: Vec3, d: Vec3, t0: f32, t1: f32) -> Option<([f32; 3], [f32; 3], f32, f32)> {
        let m = &self.to_index;
        let oi = [0, 1, 2].map(|r| m[r][0] * o.x + m[r][1] * o.y + m[r][2] * o.z + m[r][3]);
        let di = [0, 1, 2].map(|r| m[r][0] * d.x + m[r][1] * d.y + m[r][2] * d.z);
        let (mut a, mut b) = (t0, t1);
        for k in 0..3 {
            let (lo, hi) = (-0.5, self.box_hi[k]);
            if di[k] == 0.0 {
                if !(oi[k] >= lo && oi[k] <= hi) {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / di[k];
            let (p, q) = ((lo - oi[k]) * inv, (hi - oi[k]) * inv);
            a = a.max(p.min(q));
            b = b.min(p.max(q));
        }
        (b > a).then_some((oi, di, a, b))
    }

    /// Marches `[t0, t1]` of the ray `o + t d` (`d` unit, world) (module docs).
    pub fn march(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, q: &MarchQuery) -> Span {
        let Some((oi, di, a, b)) = self.clip(o, d, t0, t1) else {
            return Span::EMPTY;
        };
        with_voxels!(self.volume.voxels(), data => match self.opts.interp {
            Interp::Trilinear => self.run::<_, Tri>(data, oi, di, d, a, b, q),
            Interp::Nearest => self.run::<_, Near>(data, oi, di, d, a, b, q),
        })
    }

    /// The loop, monomorphised per voxel type and interpolation: a walk over the min/max grid's
    /// cells along the ray (3-D DDA), and the samples of each run of occupied cells.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn run<T: Voxel, S: Rule<T>>(
        &self,
        data: &[T],
        oi: [f32; 3],
        di: [f32; 3],
        d: Vec3,
        a: f32,
        b: f32,
        q: &MarchQuery,
    ) -> Span {
        let nc = self.cells.dims();
        let step = if q.coarse {
            self.step * self.opts.coarse.max(1.0)
        } else {
            self.step
        };
        let len = b - a;
        let n = (len / step).ceil().clamp(1.0, 1.0e7);
        let dt = len / n;
        let n = n as u32;
        let u = q.jitter.clamp(0.0, 0.999_999);
        let mut acc = Acc {
            tr: 1.0,
            c: Vec3::ZERO,
            t_depth: f32::INFINITY,
            done: false,
        };
        let seg = Seg {
            oi,
            di,
            d,
            a,
            dt,
            u,
        };
        // The first sample at or after `t` (may be n).
        let first_at = |t: f32| -> u32 {
            let k = ((t - a) / dt - u).ceil();
            if k >= n as f32 {
                n
            } else if k > 0.0 {
                k as u32
            } else {
                0
            }
        };
        // The cell walk. Cell c along an axis holds the indices [c·CELL, (c + 1)·CELL) (the
        // first and last cells reach the box faces); its boundaries are the planes c·CELL.
        let p_a = [0, 1, 2].map(|i| oi[i] + di[i] * a);
        let mut cell =
            [0, 1, 2].map(|i| ((p_a[i].max(0.0) * (1.0 / CELL as f32)) as u32).min(nc[i] - 1));
        let inv = di.map(|x| 1.0 / x);
        // t where the ray leaves the current cell along each axis (+∞: never, or at the box).
        let plane_t = |i: usize, c: u32| -> f32 {
            if di[i] > 0.0 && c + 1 < nc[i] {
                (((c + 1) * CELL) as f32 - oi[i]) * inv[i]
            } else if di[i] < 0.0 && c > 0 {
                ((c * CELL) as f32 - oi[i]) * inv[i]
            } else {
                f32::INFINITY
            }
        };
        let mut t_next = [0, 1, 2].map(|i| plane_t(i, cell[i]));
        // The next sample not yet taken, and where the current run of occupied cells began.
        let mut k_done = 0u32;
        let mut run_from: Option<f32> = None;
        let mut t_cur = a;
        loop {
            let ci = cell[0] as usize
                + nc[0] as usize * (cell[1] as usize + nc[1] as usize * cell[2] as usize);
            let occupied = self.occupied[ci] != 0;
            if occupied {
                run_from.get_or_insert(t_cur);
            } else if let Some(t_run) = run_from.take() {
                // One sample of margin at each end: a sample within rounding of a cell boundary
                // is taken (an empty cell's sample adds exactly nothing), never skipped.
                let k_lo = first_at(t_run).saturating_sub(1).max(k_done);
                let k_hi = (first_at(t_cur) + 1).min(n);
                if k_hi > k_lo {
                    self.take::<T, S>(data, &seg, q, k_lo, k_hi, &mut acc);
                    k_done = k_hi;
                }
                if acc.done {
                    break;
                }
            }
            let ax = if t_next[0] <= t_next[1] && t_next[0] <= t_next[2] {
                0
            } else if t_next[1] <= t_next[2] {
                1
            } else {
                2
            };
            let t_exit = t_next[ax];
            if t_exit >= b || t_exit.is_nan() {
                break;
            }
            cell[ax] = if di[ax] > 0.0 {
                cell[ax] + 1
            } else {
                cell[ax] - 1
            };
            t_next[ax] = plane_t(ax, cell[ax]);
            t_cur = t_exit;
        }
        if let Some(t_run) = run_from {
            if !acc.done {
                let k_lo = first_at(t_run).saturating_sub(1).max(k_done);
                self.take::<T, S>(data, &seg, q, k_lo, n, &mut acc);
            }
        }
        Span {
            color: acc.c.to_array(),
            transmittance: acc.tr,
            t_depth: acc.t_depth,
        }
    }

    /// Samples `k_lo..k_hi` of a march (the caller keeps them in order, each once): in blocks
    /// of eight (`lanes.rs`) where the CPU has AVX2, one by one otherwise; the same result to
    /// the bit. A method with `inline(always)`, not a closure: a closure and the sampler behind
    /// a generic `Fn` were left out of line in the workspace's release build (a call per
    /// sample).
    #[inline(always)]
    fn take<T: Voxel, S: Rule<T>>(
        &self,
        data: &[T],
        s: &Seg,
        q: &MarchQuery,
        k_lo: u32,
        k_hi: u32,
        acc: &mut Acc,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.lanes {
            // SAFETY: `lanes` is set only where the CPU has AVX2 and the voxels fit the gathers'
            // 32-bit indices (`Medium::with_cells`).
            unsafe { self.take_lanes::<T, S>(data, s, q, k_lo, k_hi, acc) };
            return;
        }
        let Seg {
            oi, di, a, dt, u, ..
        } = *s;
        for k in k_lo..k_hi {
            let t = a + (k as f32 + u) * dt;
            let p = [0, 1, 2].map(|i| oi[i] + di[i] * t);
            let raw = S::at(data, &self.lattice, p);
            let e = self.tf.at_x(raw * self.ka + self.kb);
            if e[3] <= 0.0 {
                continue;
            }
            let tau = exp_neg(-e[3] * dt);
            if self.composite::<T, S>(data, s, q, t, || [e[0], e[1], e[2]], tau, acc) {
                acc.done = true;
                return;
            }
        }
    }

    /// [`Medium::take`] eight samples at a time: `lanes::block` gives each sample's `σ`,
    /// `e^{−σΔ}` and colour node, and the samples are composited in order as in the scalar loop.
    ///
    /// # Safety
    /// The CPU has AVX2, and `data.len()` is in `4..=i32::MAX`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn take_lanes<T: Voxel, S: Rule<T>>(
        &self,
        data: &[T],
        s: &Seg,
        q: &MarchQuery,
        k_lo: u32,
        k_hi: u32,
        acc: &mut Acc,
    ) {
        use crate::lanes::{block, Consts, Gather};
        let limit = data.len() - 1 - <T as Gather>::OVERREAD;
        let c = Consts::new(
            &self.lattice,
            limit,
            s.oi,
            s.di,
            s.a,
            s.u,
            s.dt,
            self.ka,
            self.kb,
        );
        let table = self.tf.table();
        let mut k = k_lo;
        while k < k_hi {
            let b = block::<T, S>(data, &self.lattice, table, &c, k);
            let n = (k_hi - k).min(8) as usize;
            for l in 0..n {
                if b.sigma[l] <= 0.0 {
                    continue;
                }
                let (node, w) = (b.node[l] as usize, b.w[l]);
                let rgb = || {
                    let e = self.tf.node_lerp(node, w);
                    [e[0], e[1], e[2]]
                };
                if self.composite::<T, S>(data, s, q, b.t[l], rgb, b.tau[l], acc) {
                    acc.done = true;
                    return;
                }
            }
            k += 8;
        }
    }

    /// Composites one sample at `t` of extinction `σ > 0` (its step transmits `tau`, its
    /// colour is `rgb()`): `C += T (1 − τ) c`, `T *= τ`, the depth threshold; true once the
    /// transmittance in front falls below the floor.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn composite<T: Voxel, S: Sample<T>>(
        &self,
        data: &[T],
        s: &Seg,
        q: &MarchQuery,
        t: f32,
        rgb: impl FnOnce() -> [f32; 3],
        tau: f32,
        acc: &mut Acc,
    ) -> bool {
        if !q.coarse {
            let mut w = acc.tr * (1.0 - tau);
            if self.opts.shading {
                let p = [0, 1, 2].map(|i| s.oi[i] + s.di[i] * t);
                w *= self.shade::<T, S>(data, p, s.d);
            }
            let [r, g, b] = rgb();
            acc.c += Vec3::new(r, g, b) * w;
        }
        acc.tr *= tau;
        let t_front = q.tr_in * acc.tr;
        if acc.t_depth == f32::INFINITY && t_front < q.depth_tr {
            acc.t_depth = t;
        }
        t_front < q.tr_floor
    }

    /// Gradient shading factor at index `p` (see [`crate::MediumOptions::shading`]).
    #[inline(always)]
    fn shade<T: Voxel, S: Sample<T>>(&self, data: &[T], p: [f32; 3], d: Vec3) -> f32 {
        let mut gi = [0.0f32; 3];
        for (i, g) in gi.iter_mut().enumerate() {
            let (mut lo, mut hi) = (p, p);
            lo[i] -= 1.0;
            hi[i] += 1.0;
            *g = S::at(data, &self.lattice, hi) - S::at(data, &self.lattice, lo);
        }
        // ∂f/∂world_r = Σ_i ∂f/∂index_i · ∂index_i/∂world_r.
        let m = &self.to_index;
        let gw = Vec3::new(
            gi[0] * m[0][0] + gi[1] * m[1][0] + gi[2] * m[2][0],
            gi[0] * m[0][1] + gi[1] * m[1][1] + gi[2] * m[2][1],
            gi[0] * m[0][2] + gi[1] * m[1][2] + gi[2] * m[2][2],
        );
        let len = gw.length();
        if len > 0.0 && len.is_finite() {
            0.2 + 0.8 * (gw.dot(d) / len).abs()
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Affine, MediumOptions, TransferFunction, Volume, Voxels};
    use std::sync::Arc;

    /// A constant 40³ u8 volume of 1 mm voxels, centred at the origin, σ per mm from `alpha`.
    fn slab(alpha: f32, step: f32) -> Medium {
        let n = 40u32;
        let a = Affine([
            [1.0, 0.0, 0.0, -19.5],
            [0.0, 1.0, 0.0, -19.5],
            [0.0, 0.0, 1.0, -19.5],
        ]);
        let v = Volume::new(
            [n; 3],
            Voxels::U8(vec![200; (n * n * n) as usize]),
            a,
            1.0,
            0.0,
        )
        .unwrap();
        let tf =
            TransferFunction::new((0.0, 255.0), 1.0, |_| [0.2, 0.4, 0.8], move |_| alpha).unwrap();
        let opts = MediumOptions {
            step,
            ..MediumOptions::default()
        };
        Medium::new(Arc::new(v), tf, opts)
    }

    fn q(jitter: f32) -> MarchQuery {
        MarchQuery {
            jitter,
            tr_in: 1.0,
            tr_floor: 0.0,
            depth_tr: 0.5,
            coarse: false,
        }
    }

    #[test]
    fn homogeneous_slab_transmits_exp_minus_sigma_l_at_any_step() {
        let alpha = 0.05f32;
        let sigma = -(1.0 - alpha as f64).ln();
        for step in [0.1, 0.5, 1.7] {
            let m = slab(alpha, step);
            // Through the whole box (L = 40) along x, and a clipped piece (L = 7.3) obliquely.
            let o = Vec3::new(-100.0, 0.3, -0.2);
            let s = m.march(o, Vec3::X, 0.0, f32::INFINITY, &q(0.37));
            let want = (-sigma * 40.0).exp();
            assert!(
                (s.transmittance as f64 / want - 1.0).abs() < 0.01,
                "{step}: {s:?} {want}"
            );
            let d = Vec3::new(1.0, 0.5, 0.2).normalize();
            let s = m.march(Vec3::ZERO, d, 1.0, 8.3, &q(0.9));
            let want = (-sigma * 7.3).exp();
            assert!(
                (s.transmittance as f64 / want - 1.0).abs() < 0.01,
                "{step}: {s:?} {want}"
            );
            // Emission of a homogeneous slab: (1 − T) c.
            for (ch, c) in [0.2, 0.4, 0.8].iter().enumerate() {
                let e = (1.0 - want) * c;
                assert!((s.color[ch] as f64 - e).abs() < 1e-3 * e.max(1e-3), "{s:?}");
            }
            // A ray that misses the box sees nothing.
            let miss = m.march(Vec3::new(0.0, 30.0, 0.0), Vec3::X, -100.0, 100.0, &q(0.5));
            assert_eq!(miss, Span::EMPTY);
        }
    }

    #[test]
    fn empty_space_is_skipped_exactly() {
        // A 64 x 8 x 8 volume: zero except x in 40..48, a TF that is 0 for value 0.
        let dims = [64u32, 8, 8];
        let raw: Vec<u8> = (0..64 * 64)
            .map(|n| if (40..48).contains(&(n % 64)) { 255 } else { 0 })
            .collect();
        let v = Volume::new(dims, Voxels::U8(raw), Affine::IDENTITY, 1.0, 0.0).unwrap();
        let tf = TransferFunction::new((0.0, 255.0), 1.0, |x| [x, x, x], |x| 0.2 * x).unwrap();
        let m = Medium::new(Arc::new(v), tf, MediumOptions::default());
        assert_eq!(
            m.occupied.iter().filter(|&&o| o == 1).count(),
            2,
            "cells 4 and 5 only"
        );
        // Brute force: the same quadrature with no skipping.
        let o = Vec3::new(-3.0, 3.2, 4.1);
        let d = Vec3::new(1.0, 0.02, -0.01).normalize();
        let s = m.march(o, d, 0.0, f32::INFINITY, &q(0.25));
        let (_, oi, a, b) = {
            let (oi, di, a, b) = m.clip(o, d, 0.0, f32::INFINITY).unwrap();
            (di, oi, a, b)
        };
        let n = ((b - a) / m.step).ceil();
        let dt = (b - a) / n;
        let mut tr = 1.0f32;
        for k in 0..n as u32 {
            let t = a + (k as f32 + 0.25) * dt;
            let p = [oi[0] + d.x * t, oi[1] + d.y * t, oi[2] + d.z * t];
            let e = m.tf.at_x(m.raw_at(p) * m.ka + m.kb);
            tr *= (-e[3] * dt).exp();
        }
        assert!((s.transmittance - tr).abs() < 1e-5, "{s:?} vs {tr}");
        assert!(s.transmittance < 0.5);
    }

    /// The march's quadrature with no skipping at all: every sample of the clipped segment.
    fn brute_force(m: &Medium, o: Vec3, d: Vec3, t0: f32, t1: f32, q: &MarchQuery) -> Span {
        let Some((oi, di, a, b)) = m.clip(o, d, t0, t1) else {
            return Span::EMPTY;
        };
        let step = if q.coarse {
            m.step * m.opts.coarse
        } else {
            m.step
        };
        let n = ((b - a) / step).ceil().max(1.0);
        let dt = (b - a) / n;
        let (mut tr, mut c) = (1.0f32, [0.0f32; 3]);
        for k in 0..n as u32 {
            let t = a + (k as f32 + q.jitter) * dt;
            let p = [0, 1, 2].map(|i| oi[i] + di[i] * t);
            let e = m.tf.at_x(m.raw_at(p) * m.ka + m.kb);
            let tau = exp_neg(-e[3] * dt);
            for ch in 0..3 {
                c[ch] += e[ch] * tr * (1.0 - tau);
            }
            tr *= tau;
        }
        Span {
            color: if q.coarse { [0.0; 3] } else { c },
            transmittance: tr,
            t_depth: f32::INFINITY,
        }
    }

    #[test]
    fn cell_walk_matches_brute_force_on_random_rays() {
        // 37 x 29 x 23 (no side a multiple of the cell), two blobs in an empty field, rotated
        // anisotropic voxels; a TF that is exactly 0 below x = 0.3.
        let dims = [37u32, 29, 23];
        let mut raw = vec![0u8; (37 * 29 * 23) as usize];
        for k in 0..23 {
            for j in 0..29 {
                for i in 0..37 {
                    let blob = |c: [f32; 3], r: f32| {
                        let d2 = (i as f32 - c[0]).powi(2)
                            + (j as f32 - c[1]).powi(2)
                            + (k as f32 - c[2]).powi(2);
                        (255.0 * (1.0 - d2 / (r * r))).max(0.0)
                    };
                    let v = blob([9.0, 20.0, 6.0], 6.5).max(blob([28.0, 8.0, 17.0], 5.0));
                    raw[i + 37 * (j + 29 * k)] = v as u8;
                }
            }
        }
        let (s, c) = (0.4f64.sin(), 0.4f64.cos());
        let aff = Affine([
            [0.9 * c, -1.1 * s, 0.0, -10.0],
            [0.9 * s, 1.1 * c, 0.0, -12.0],
            [0.0, 0.0, 1.3, -14.0],
        ]);
        let v = Arc::new(Volume::new(dims, Voxels::U8(raw), aff, 1.0, 0.0).unwrap());
        let tf = TransferFunction::new(
            (0.0, 255.0),
            1.0,
            |x| [x, 1.0 - x, 0.5],
            |x| ((x - 0.3) * 0.4).max(0.0),
        )
        .unwrap();
        for interp in [Interp::Trilinear, Interp::Nearest] {
            let opts = MediumOptions {
                interp,
                step: 0.7,
                ..MediumOptions::default()
            };
            let m = Medium::new(v.clone(), tf.clone(), opts);
            let full = m.occupied.iter().filter(|&&o| o == 1).count();
            assert!(full > 0 && full < m.occupied.len() / 2, "{full}");
            let mut x = 0.377f64;
            let mut rnd = || {
                x = (x * 7919.0 + 0.1234).fract();
                x as f32
            };
            let mut hits = 0;
            for r in 0..400 {
                let o = Vec3::new(
                    rnd() * 80.0 - 40.0,
                    rnd() * 80.0 - 40.0,
                    rnd() * 80.0 - 40.0,
                );
                // Towards one of the blobs, or anywhere near the box.
                let centre = match r % 3 {
                    0 => v.world_of([9.0, 20.0, 6.0]),
                    1 => v.world_of([28.0, 8.0, 17.0]),
                    _ => Vec3::ZERO,
                };
                let target = centre + Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 12.0;
                let mut d = (target - o).normalize();
                if r % 10 == 0 {
                    // Axis-parallel rays (one or two zero components of the index direction
                    // would need an axis-aligned affine; these are parallel in world space).
                    d = [Vec3::X, -Vec3::Y, Vec3::Z][r / 10 % 3];
                }
                let (t0, t1) = if r % 3 == 0 {
                    (0.0, f32::INFINITY)
                } else {
                    let t = (target - o).length();
                    (t * rnd(), t * (0.5 + rnd()))
                };
                let mut qq = q(rnd());
                qq.coarse = r % 4 == 0;
                let got = m.march(o, d, t0, t1, &qq);
                let want = brute_force(&m, o, d, t0, t1, &qq);
                assert!(
                    (got.transmittance - want.transmittance).abs() < 1e-6
                        && (0..3).all(|ch| (got.color[ch] - want.color[ch]).abs() < 1e-5),
                    "{interp:?} ray {r}: {got:?} vs {want:?}"
                );
                hits += (want.transmittance < 0.99) as u32;
            }
            assert!(hits > 100, "{hits} rays through the blobs");
        }
    }

    /// A smooth random field over `dims` in `[0, 1)`: a few random plane waves.
    fn field(dims: [u32; 3], seed: f64) -> Vec<f64> {
        let mut x = seed;
        let mut rnd = || {
            x = (x * 5521.0 + 0.4321).fract();
            x
        };
        let waves: Vec<[f64; 4]> = (0..4)
            .map(|_| [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5, rnd() * 6.0])
            .collect();
        let mut out = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let s: f64 = waves
                        .iter()
                        .map(|w| (w[0] * i as f64 + w[1] * j as f64 + w[2] * k as f64 + w[3]).sin())
                        .sum();
                    out.push((s / 8.0 + 0.5).clamp(0.0, 0.999));
                }
            }
        }
        out
    }

    #[test]
    fn eight_lane_march_equals_the_scalar_march_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        let expect_lanes = is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let expect_lanes = false;
        let mut x = 0.2718f64;
        let mut rnd = move || {
            x = (x * 6007.0 + 0.1618).fract();
            x as f32
        };
        let (mut blocks_checked, mut stops) = (0, 0);
        // An axis of one voxel (no +x corner), and sides that are not multiples of 8.
        for dims in [[23u32, 17, 11], [1, 9, 7], [12, 1, 5]] {
            let f = field(dims, 0.37 + dims[0] as f64 * 0.01);
            let count = f.len();
            let mut typed = vec![
                (
                    Voxels::U8(f.iter().map(|&v| (v * 256.0) as u8).collect()),
                    0.0,
                    255.0,
                ),
                (
                    Voxels::I8(f.iter().map(|&v| (v * 256.0 - 128.0) as i8).collect()),
                    -128.0,
                    127.0,
                ),
                (
                    Voxels::U16(f.iter().map(|&v| (v * 65536.0) as u16).collect()),
                    0.0,
                    65535.0,
                ),
                (
                    Voxels::I16(f.iter().map(|&v| (v * 65536.0 - 32768.0) as i16).collect()),
                    -32768.0,
                    32767.0,
                ),
                (
                    Voxels::U32(f.iter().map(|&v| (v * 4.0e9) as u32).collect()),
                    0.0,
                    4.0e9,
                ),
                (
                    Voxels::I32(f.iter().map(|&v| (v * 4.0e9 - 2.0e9) as i32).collect()),
                    -2.0e9,
                    2.0e9,
                ),
                (
                    Voxels::F32(f.iter().map(|&v| v as f32 * 3.0 - 1.0).collect()),
                    -1.0,
                    2.0,
                ),
                (
                    Voxels::F64(f.iter().map(|&v| v * 3.0 - 1.0).collect()),
                    -1.0,
                    2.0,
                ),
            ];
            // A NaN voxel in the float volumes: the samples that touch it add nothing.
            for (v, _, _) in &mut typed {
                match v {
                    Voxels::F32(d) => d[count / 2] = f32::NAN,
                    Voxels::F64(d) => d[count / 3] = f64::NAN,
                    _ => {}
                }
            }
            let aff = Affine([
                [0.8, 0.3, 0.0, -9.0],
                [-0.2, 1.1, 0.1, -8.0],
                [0.0, 0.2, 1.4, -7.0],
            ]);
            for (voxels, lo, hi) in typed {
                let name = voxels.type_name();
                let v = Arc::new(Volume::new(dims, voxels, aff, 1.0, 0.0).unwrap());
                let tf = TransferFunction::new(
                    (lo, hi),
                    1.0,
                    |x| [x, 1.0 - x, 0.5 * x],
                    |x| ((x - 0.3) * 1.5).clamp(0.0, 1.0),
                )
                .unwrap();
                for interp in [Interp::Trilinear, Interp::Nearest] {
                    for shading in [false, true] {
                        let opts = MediumOptions {
                            interp,
                            shading,
                            step: 0.45,
                            ..MediumOptions::default()
                        };
                        let lanes = Medium::new(v.clone(), tf.clone(), opts);
                        assert_eq!(lanes.lanes, expect_lanes, "{name}");
                        let mut scalar = lanes.clone();
                        scalar.lanes = false;
                        let mut hits = 0;
                        for r in 0..120 {
                            let o = Vec3::new(
                                rnd() * 60.0 - 30.0,
                                rnd() * 60.0 - 30.0,
                                rnd() * 60.0 - 30.0,
                            );
                            // Towards the far corner of the voxels (the end of the array, where
                            // the gathers hand over to the scalar sampler) or anywhere in the box.
                            let far = v.world_of(dims.map(|n| n as f64 - 1.0));
                            let aim = if r % 3 == 0 {
                                far
                            } else {
                                v.world_of(dims.map(|n| n as f64 * rnd() as f64))
                            };
                            let d = (aim + Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) - o)
                                .normalize();
                            let qq = MarchQuery {
                                jitter: rnd(),
                                tr_in: 0.2 + rnd(),
                                tr_floor: if r % 2 == 0 {
                                    1.0 / 1024.0
                                } else {
                                    0.3 * rnd()
                                },
                                depth_tr: 0.5,
                                coarse: r % 4 == 0,
                            };
                            let (t0, t1) = if r % 5 == 0 {
                                (3.0 + 20.0 * rnd(), 20.0 + 30.0 * rnd())
                            } else {
                                (0.0, f32::INFINITY)
                            };
                            let got = lanes.march(o, d, t0, t1, &qq);
                            let want = scalar.march(o, d, t0, t1, &qq);
                            assert_eq!(got, want, "{name} {interp:?} shading {shading} ray {r}");
                            hits += (want.transmittance < 0.95) as u32;
                            stops += (want.transmittance * qq.tr_in < qq.tr_floor) as u32;
                            blocks_checked += 1;
                        }
                        assert!(hits > 30, "{name} {interp:?}: {hits} hits");
                    }
                }
            }
        }
        assert_eq!(blocks_checked, 3 * 8 * 2 * 2 * 120);
        // Rays that reach the floor inside a block stop at the same sample.
        assert!(stops > 100, "{stops} early stops");
    }

    #[test]
    fn fast_exp_is_exp() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let x = -(i as f32) * 4.35e-4;
            let want = (x as f64).exp();
            let got = exp_neg(x) as f64;
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(worst < 6e-6, "{worst}");
        for i in 0..=10_000 {
            let x = -(i as f32) * 1e-4;
            assert!(
                (exp_neg(x) as f64 / (x as f64).exp() - 1.0).abs() < 3e-7,
                "{x}"
            );
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-100.0), 0.0);
        assert_eq!(exp_neg(f32::NEG_INFINITY), 0.0);
        let x = -86.9f32;
        assert!((exp_neg(x) as f64 / (x as f64).exp() - 1.0).abs() < 6e-6);
    }

    #[test]
    fn early_stop_and_depth() {
        let m = slab(0.5, 0.5);
        let mut qq = q(0.5);
        qq.tr_floor = 1.0 / 1024.0;
        let s = m.march(
            Vec3::new(-100.0, 0.0, 0.0),
            Vec3::X,
            0.0,
            f32::INFINITY,
            &qq,
        );
        assert!(
            s.transmittance < 1.0 / 1024.0 && s.transmittance > 1.0 / 4096.0,
            "{s:?}"
        );
        // T = 2^-x after x mm from the face at t = 80: below 1/2 after the second 0.5 mm step.
        assert!((s.t_depth - 80.75).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn sampler_matches_the_volume_values() {
        let dims = [5u32, 4, 3];
        let raw: Vec<i16> = (0..60).map(|n| (n * 7 % 23) as i16 - 5).collect();
        let v = Volume::new(dims, Voxels::I16(raw), Affine::IDENTITY, 1.0, 0.0).unwrap();
        let Voxels::I16(d) = v.voxels() else {
            unreachable!()
        };
        let l = Lattice::new(dims);
        for (i, j, k) in [(0, 0, 0), (4, 3, 2), (2, 1, 1)] {
            assert_eq!(
                trilinear(d, &l, [i as f32, j as f32, k as f32]),
                v.value(i, j, k) as f32
            );
            assert_eq!(
                nearest(d, &l, [i as f32 + 0.4, j as f32 - 0.4, k as f32]),
                v.value(i, j, k) as f32
            );
        }
        // Midway between two x neighbours: their mean; clamped past the edge centre.
        let m = trilinear(d, &l, [1.5, 2.0, 1.0]);
        assert_eq!(m, (v.value(1, 2, 1) + v.value(2, 2, 1)) as f32 / 2.0);
        assert_eq!(trilinear(d, &l, [-0.4, 0.0, 0.0]), v.value(0, 0, 0) as f32);
        // The same rule as the volume's own sampler, anywhere in the box.
        let mut x = 0.123f64;
        for _ in 0..500 {
            let q = [0, 1, 2].map(|a| {
                x = (x * 997.0 + 0.31).fract();
                -0.5 + x * dims[a] as f64
            });
            let want = v.sample_trilinear(q).unwrap();
            let got = trilinear(d, &l, q.map(|c| c as f32)) as f64;
            assert!((got - want).abs() < 1e-4, "{q:?}: {got} vs {want}");
            let want = v.sample_nearest(q).unwrap();
            assert_eq!(nearest(d, &l, q.map(|c| c as f32)) as f64, want, "{q:?}");
        }
    }

    /// The straightforward f32 trilinear (each corner clamped on its own), the fast one's
    /// reference.
    fn trilinear_clamped<T: Voxel>(data: &[T], dims: [u32; 3], q: [f32; 3]) -> f32 {
        let axis = |x: f32, n: u32| {
            let x = x.clamp(0.0, (n - 1) as f32);
            let i0 = (x as usize).min(n as usize - 1);
            (i0, (i0 + 1).min(n as usize - 1), x - i0 as f32)
        };
        let (x0, x1, fx) = axis(q[0], dims[0]);
        let (y0, y1, fy) = axis(q[1], dims[1]);
        let (z0, z1, fz) = axis(q[2], dims[2]);
        let (nx, ny) = (dims[0] as usize, dims[1] as usize);
        let at = |i: usize, j: usize, k: usize| data[i + nx * (j + ny * k)].f();
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let c0 = |z| {
            lerp(
                lerp(at(x0, y0, z), at(x1, y0, z), fx),
                lerp(at(x0, y1, z), at(x1, y1, z), fx),
                fy,
            )
        };
        lerp(c0(z0), c0(z1), fz)
    }

    #[test]
    fn fast_trilinear_equals_the_clamped_corner_rule() {
        let mut x = 0.61f64;
        let mut rnd = || {
            x = (x * 6113.0 + 0.377).fract();
            x as f32
        };
        // Axes of one voxel included: their upper corner is the lower one.
        for dims in [[6u32, 5, 4], [1, 7, 3], [9, 1, 1], [2, 2, 2]] {
            let count = (dims[0] * dims[1] * dims[2]) as usize;
            let bytes: Vec<u8> = (0..count).map(|i| (i * 37 % 251) as u8).collect();
            let floats: Vec<f32> = (0..count).map(|i| (i as f32 * 0.37).sin() * 1e3).collect();
            let l = Lattice::new(dims);
            for _ in 0..2000 {
                // Anywhere in the box and a little past it (the march clamps the same way).
                let q = [0, 1, 2].map(|a| -1.0 + rnd() * (dims[a] as f32 + 1.0));
                let (fast, slow) = (trilinear(&bytes, &l, q), trilinear_clamped(&bytes, dims, q));
                assert!(
                    (fast - slow).abs() <= 1e-4,
                    "{dims:?} {q:?}: {fast} vs {slow}"
                );
                let (fast, slow) = (
                    trilinear(&floats, &l, q),
                    trilinear_clamped(&floats, dims, q),
                );
                assert!(
                    (fast - slow).abs() <= 1e-3,
                    "{dims:?} {q:?}: {fast} vs {slow}"
                );
            }
            // At the voxel centres both are the voxel, exactly.
            for n in 0..count {
                let c = [
                    n % dims[0] as usize,
                    n / dims[0] as usize % dims[1] as usize,
                    n / (dims[0] * dims[1]) as usize,
                ];
                let q = c.map(|v| v as f32);
                assert_eq!(trilinear(&bytes, &l, q), bytes[n] as f32, "{dims:?} {c:?}");
                assert_eq!(nearest(&bytes, &l, q), bytes[n] as f32);
            }
        }
    }
}
