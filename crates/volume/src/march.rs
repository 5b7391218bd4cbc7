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
//! Empty space is skipped through the min/max grid ([`crate::cells`]): a sample in a cell where
//! the transfer function is 0 over the cell's range jumps to the first sample past the cell's
//! exit (those samples would have added exactly nothing). The march stops once the transmittance
//! in front of the segment times its own falls below the caller's floor (the renderers' `T_MIN`).
//!
//! The sampler reads the stored type directly (the match on the voxel type is outside the loop)
//! and is the same trilinear / nearest rule as `Volume::sample_trilinear` (clamped to the edge
//! voxels inside the box), in f32.

use gtubes_math::Vec3;

use crate::cells::CELL;
use crate::medium::{Interp, Medium};
use crate::Voxels;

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

/// A stored voxel type, read as f32.
pub(crate) trait Voxel: Copy {
    fn f(self) -> f32;
}

macro_rules! voxel {
    ($($t:ty),*) => { $(impl Voxel for $t { #[inline(always)] fn f(self) -> f32 { self as f32 } })* };
}
voxel!(u8, i8, u16, i16, u32, i32, f32, f64);

/// Runs `$body` with `$d` bound to the typed voxel slice.
macro_rules! with_voxels {
    ($v:expr, $d:ident => $body:expr) => {
        match $v {
            Voxels::U8($d) => $body,
            Voxels::I8($d) => $body,
            Voxels::U16($d) => $body,
            Voxels::I16($d) => $body,
            Voxels::U32($d) => $body,
            Voxels::I32($d) => $body,
            Voxels::F32($d) => $body,
            Voxels::F64($d) => $body,
        }
    };
}

/// Lower corner, upper corner and weight along one axis, the index clamped to `[0, n − 1]`.
#[inline(always)]
fn axis(x: f32, n: u32) -> (usize, usize, f32) {
    let x = x.clamp(0.0, (n - 1) as f32);
    let i0 = (x as usize).min(n as usize - 1);
    let i1 = (i0 + 1).min(n as usize - 1);
    (i0, i1, x - i0 as f32)
}

/// The raw trilinear value at index `q` (clamped to the edge voxels).
#[inline(always)]
pub(crate) fn trilinear<T: Voxel>(data: &[T], dims: [u32; 3], q: [f32; 3]) -> f32 {
    let (x0, x1, fx) = axis(q[0], dims[0]);
    let (y0, y1, fy) = axis(q[1], dims[1]);
    let (z0, z1, fz) = axis(q[2], dims[2]);
    let nx = dims[0] as usize;
    let nxy = nx * dims[1] as usize;
    let (r00, r10, r01, r11) = (
        nx * y0 + nxy * z0,
        nx * y1 + nxy * z0,
        nx * y0 + nxy * z1,
        nx * y1 + nxy * z1,
    );
    let at = |i: usize| data[i].f();
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let c00 = lerp(at(r00 + x0), at(r00 + x1), fx);
    let c10 = lerp(at(r10 + x0), at(r10 + x1), fx);
    let c01 = lerp(at(r01 + x0), at(r01 + x1), fx);
    let c11 = lerp(at(r11 + x0), at(r11 + x1), fx);
    lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz)
}

/// The raw value of the voxel containing index `q` (clamped).
#[inline(always)]
fn nearest<T: Voxel>(data: &[T], dims: [u32; 3], q: [f32; 3]) -> f32 {
    let i = |a: usize| ((q[a] + 0.5).floor().max(0.0) as usize).min(dims[a] as usize - 1);
    data[i(0) + dims[0] as usize * (i(1) + dims[1] as usize * i(2))].f()
}

impl Medium {
    /// The raw value at index `q` by the medium's interpolation (no box check).
    #[inline]
    pub(crate) fn raw_at(&self, q: [f32; 3]) -> f32 {
        let dims = self.volume.dims();
        with_voxels!(self.volume.voxels(), d => match self.opts.interp {
            Interp::Trilinear => trilinear(d, dims, q),
            Interp::Nearest => nearest(d, dims, q),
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
            Interp::Trilinear => self.run(data, trilinear, oi, di, d, a, b, q),
            Interp::Nearest => self.run(data, nearest, oi, di, d, a, b, q),
        })
    }

    /// The loop, monomorphised per voxel type and interpolation.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn run<T: Voxel>(
        &self,
        data: &[T],
        sample: fn(&[T], [u32; 3], [f32; 3]) -> f32,
        oi: [f32; 3],
        di: [f32; 3],
        d: Vec3,
        a: f32,
        b: f32,
        q: &MarchQuery,
    ) -> Span {
        let dims = self.volume.dims();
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
        let shading = self.opts.shading && !q.coarse;
        let (mut tr, mut c) = (1.0f32, Vec3::ZERO);
        let mut t_depth = f32::INFINITY;
        let mut k = 0u32;
        // Samples below `k_cell` lie in an occupied cell already checked.
        let mut k_cell = 0u32;
        while k < n {
            let t = a + (k as f32 + u) * dt;
            let p = [0, 1, 2].map(|i| oi[i] + di[i] * t);
            if k >= k_cell {
                let cell = [0, 1, 2]
                    .map(|i| ((p[i].max(0.0) * (1.0 / CELL as f32)) as u32).min(nc[i] - 1));
                let ci = cell[0] as usize
                    + nc[0] as usize * (cell[1] as usize + nc[1] as usize * cell[2] as usize);
                // The first sample past the cell's exit.
                let mut t_exit = f32::INFINITY;
                for i in 0..3 {
                    if di[i] > 0.0 {
                        t_exit = t_exit.min((((cell[i] + 1) * CELL) as f32 - oi[i]) / di[i]);
                    } else if di[i] < 0.0 {
                        t_exit = t_exit.min(((cell[i] * CELL) as f32 - oi[i]) / di[i]);
                    }
                }
                let next = ((t_exit - a) / dt - u).ceil();
                let next = if next.is_finite() && next > k as f32 {
                    (next.min(n as f32)) as u32
                } else {
                    k + 1
                };
                if self.occupied[ci] == 0 {
                    k = next;
                    continue;
                }
                k_cell = next;
            }
            k += 1;
            let raw = sample(data, dims, p);
            let e = self.tf.at_x(raw * self.ka + self.kb);
            if e[3] <= 0.0 {
                continue;
            }
            let tau = exp_neg(-e[3] * dt);
            if !q.coarse {
                let mut w = tr * (1.0 - tau);
                if shading {
                    w *= self.shade(data, sample, dims, p, d);
                }
                c += Vec3::new(e[0], e[1], e[2]) * w;
            }
            tr *= tau;
            let t_front = q.tr_in * tr;
            if t_depth == f32::INFINITY && t_front < q.depth_tr {
                t_depth = t;
            }
            if t_front < q.tr_floor {
                break;
            }
        }
        Span {
            color: c.to_array(),
            transmittance: tr,
            t_depth,
        }
    }

    /// Gradient shading factor at index `p` (see [`crate::MediumOptions::shading`]).
    #[inline(always)]
    fn shade<T: Voxel>(
        &self,
        data: &[T],
        sample: fn(&[T], [u32; 3], [f32; 3]) -> f32,
        dims: [u32; 3],
        p: [f32; 3],
        d: Vec3,
    ) -> f32 {
        let mut gi = [0.0f32; 3];
        for (i, g) in gi.iter_mut().enumerate() {
            let (mut lo, mut hi) = (p, p);
            lo[i] -= 1.0;
            hi[i] += 1.0;
            *g = sample(data, dims, hi) - sample(data, dims, lo);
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
    use crate::{Affine, MediumOptions, TransferFunction, Volume};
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
        for (i, j, k) in [(0, 0, 0), (4, 3, 2), (2, 1, 1)] {
            assert_eq!(
                trilinear(d, dims, [i as f32, j as f32, k as f32]),
                v.value(i, j, k) as f32
            );
            assert_eq!(
                nearest(d, dims, [i as f32 + 0.4, j as f32 - 0.4, k as f32]),
                v.value(i, j, k) as f32
            );
        }
        // Midway between two x neighbours: their mean; clamped past the edge centre.
        let m = trilinear(d, dims, [1.5, 2.0, 1.0]);
        assert_eq!(m, (v.value(1, 2, 1) + v.value(2, 2, 1)) as f32 / 2.0);
        assert_eq!(
            trilinear(d, dims, [-0.4, 0.0, 0.0]),
            v.value(0, 0, 0) as f32
        );
        // The same rule as the volume's own sampler, anywhere in the box.
        let mut x = 0.123f64;
        for _ in 0..500 {
            let q = [0, 1, 2].map(|a| {
                x = (x * 997.0 + 0.31).fract();
                -0.5 + x * dims[a] as f64
            });
            let want = v.sample_trilinear(q).unwrap();
            let got = trilinear(d, dims, q.map(|c| c as f32)) as f64;
            assert!((got - want).abs() < 1e-4, "{q:?}: {got} vs {want}");
            let want = v.sample_nearest(q).unwrap();
            assert_eq!(nearest(d, dims, q.map(|c| c as f32)) as f64, want, "{q:?}");
        }
    }
}
