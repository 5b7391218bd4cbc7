//! Closest hit for a packet of [`PACKET`] coherent rays (a 4 × 2 block of primary rays) through
//! the 8-wide tree together, SIMD over the rays.
//!
//! The rays of a packet are split by the signs of their directions (one class per octant; a
//! block of primary rays is almost always one class), so that every ray of a class enters each
//! slab through the same plane. A class then walks the tree as one: at a node, each used child
//! box is tested against all eight rays in one AVX pass (the child's six planes broadcast, the
//! rays' origins and inverse directions in lanes; below, only leaf boxes get this test when the
//! frustum test is available), which is exactly the single-ray slab test of
//! `simd.rs` (same operations in the same order, the same robust far scaling and NaN-dropping
//! order), done lane by lane. So a ray is active in a child exactly when the single-ray traversal
//! would enter that child at the same `t_max`. A child is entered with the lanes that hit it (and
//! were active in the parent); children are visited nearest first by the smallest entry distance
//! of their lanes, and the others wait on a stack with their per-lane entry distances, which are
//! compared with the lanes' shrinking `t_max` when they are popped (the single-ray cull, per
//! lane). A leaf is handed to the caller with its active lanes, and the caller runs the exact
//! primitive test for each of them, lowering each lane's `t_max`.
//!
//! Before the per-ray tests, a node is tested once against the class's frustum, in one AVX
//! pass over its eight children like a single ray (Boulos et al. 2006's interval test): when the
//! rays share their origin, the entry of each ray into a slab lies between the entries computed
//! with the smallest and the largest inverse direction of the class on that axis (a product with
//! a fixed `plane - origin` is monotone in the inverse direction, and so is its rounding), so a
//! box whose interval entry exceeds its interval exit is missed by every ray of the class and
//! needs no per-ray test. The interval entry is also the sort key. An inner child that passes it
//! is entered with all the parent's active rays, with the interval entry standing for each
//! lane's entry (a lower bound of it, so the pop cull stays safe); only leaf children get the
//! per-ray test, whose lanes go to the primitive test. Measured on the 1M-link scenes (1024²,
//! 2 threads, CPU s per frame, docs/benchmarks.md): without the frustum test 0.27–0.29 / 0.83–0.87
//! (neuron fitted / near) against 0.21–0.23 / 0.55–0.68 with it; per-ray tests at every
//! inner node as well cost 0.02–0.06 s more on the near views, the same on the fitted ones.
//! Classes whose rays do not share an origin, or have a zero direction component, skip the
//! frustum and test every child per ray.
//!
//! When a subtree is entered with at most [`SINGLE`] active ray, it finishes it with the
//! single-ray loop (`traverse.rs`), as Embree's "hybrid" packet traversal does (thresholds 2–4
//! were measured no faster, 4 slower on the near view).
//!
//! Several packets as one ([`closest_packets8`], `K` registers of eight rays, up to 64): the
//! ray caster traces a block's 4 × 2 pixels at all the samples of a pass (or 4 × 4 centre
//! rays) together. Classes whose rays share their origin walk the frustum of all of them, so a
//! node's frustum test is paid once for up to 64 rays; pending entries hold only the frustum
//! entry and the lanes (no per-lane distances: the pop cull compares each lane's `t_max` with
//! the frustum entry, a lower bound of its own), and a leaf child's exact per-ray test is made
//! when it is popped, register by register, with the lanes' `t_max` of that moment. Measured
//! (docs/benchmarks.md): a sample of a 17-sample frame on the neuron went from 0.20 to 0.15
//! CPU s, 0.78–0.90× a one-sample frame (1.07–1.24× before); 4 × 4 centre rays (two registers) against 4 × 2 ones
//! through this walk: the same on the neuron, about 9% faster on stream-var; 4 × 4 pixels at 4
//! samples instead of 4 × 2 at 8: slower on the neuron's fitted view.
//!
//! Why this gives the single-ray answer: every box on the path from the root to the primitive a
//! ray hits first contains that hit point, so the ray's slab test at any `t_max` not below the
//! hit passes for all of them (the test is conservative), whatever order the leaves come in, and
//! the leaf test keeps the nearest hit (`t < t_max`, strictly). Depths are therefore identical.
//! Only the choice between two primitives hit at exactly the same `t` may differ, as it would
//! with another child order.

use crate::node::{is_leaf, leaf_range, plane, Node8, EMPTY};
use crate::simd::{avx::RayAvx, FAR_SCALE};
use crate::traverse::{closest_loop, STACK};
use crate::PACKET;
use gtubes_math::Ray;
use std::arch::x86_64::*;
use std::mem::MaybeUninit;

/// Subtrees entered with this many active rays or fewer are finished ray by ray.
const SINGLE: u32 = 1;

/// A pending child: the active lanes' entry distances, its code, the lanes, and the smallest
/// entry (the sort key).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Entry {
    tn: __m256,
    code: u32,
    lanes: u32,
    key: f32,
}

/// The class's near and far plane of each axis and `t_min` broadcast.
struct Planes {
    near: [usize; 3],
    far: [usize; 3],
    t_min: __m256,
}

/// Per-class constants: the rays' origins and inverse directions in lanes, the class's
/// planes.
struct Pre {
    org: [__m256; 3],
    inv: [__m256; 3],
    planes: Planes,
    /// The frustum of the class (module docs), when its rays share their origin and no
    /// direction component is zero: the origin and the smallest and largest inverse direction
    /// of each axis over the class, broadcast (the lanes are the eight children there).
    frustum: Option<Frustum>,
}

struct Frustum {
    org: [__m256; 3],
    inv_lo: [__m256; 3],
    inv_hi: [__m256; 3],
}

/// Calls the leaf closure out of line, as the single-ray loop does (`traverse.rs`).
#[inline(never)]
#[target_feature(enable = "avx2,popcnt")]
fn leaf_packet<F: FnMut(u32, u32, u32, &mut [f32; PACKET])>(
    leaf: &mut F,
    lanes: u32,
    first: u32,
    count: u32,
    t_max: &mut [f32; PACKET],
) {
    leaf(lanes, first, count, t_max)
}

/// The smallest of eight floats.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn hmin(v: __m256) -> f32 {
    let m = _mm_min_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_min_ss(m, _mm_shuffle_ps::<1>(m, m));
    _mm_cvtss_f32(m)
}

/// All-ones in the lanes of `bits`.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn lane_mask(bits: u32) -> __m256 {
    let one = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let b = _mm256_and_si256(_mm256_set1_epi32(bits as i32), one);
    _mm256_castsi256_ps(_mm256_cmpeq_epi32(b, one))
}

impl Frustum {
    /// Children that some ray of the class may hit (a superset of the union of the lanes'
    /// hits), and the smallest entry any of them can have per child (the sort key), in one pass
    /// over the eight children. `t_max` is the largest `t_max` of the class.
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn children(&self, pre: &Planes, n: &Node8, t_max: f32) -> (u32, __m256) {
        let p = n.planes.as_ptr() as *const f32;
        // SAFETY: `Node8` is 32-aligned with 32-byte plane rows, plane indices below 6.
        let ld = |k: usize| unsafe { _mm256_load_ps(p.add(8 * k)) };
        // Per axis: the near distance is monotone in the inverse direction for a fixed
        // `plane - o`, and so is its rounding, so the lanes' rounded entries lie between those
        // of the two extreme inverse directions (likewise the exits).
        let near = |a: usize| {
            let d = _mm256_sub_ps(ld(pre.near[a]), self.org[a]);
            _mm256_min_ps(
                _mm256_mul_ps(d, self.inv_lo[a]),
                _mm256_mul_ps(d, self.inv_hi[a]),
            )
        };
        let far = |a: usize| {
            let d = _mm256_sub_ps(ld(pre.far[a]), self.org[a]);
            _mm256_max_ps(
                _mm256_mul_ps(d, self.inv_lo[a]),
                _mm256_mul_ps(d, self.inv_hi[a]),
            )
        };
        let lo = _mm256_max_ps(
            near(0),
            _mm256_max_ps(near(1), _mm256_max_ps(near(2), pre.t_min)),
        );
        let hi = _mm256_min_ps(far(0), _mm256_min_ps(far(1), far(2)));
        let hi = _mm256_min_ps(
            _mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)),
            _mm256_set1_ps(t_max),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
        (mask, lo)
    }
}

/// The largest of eight floats.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn hmax(v: __m256) -> f32 {
    let m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_max_ss(m, _mm_shuffle_ps::<1>(m, m));
    _mm_cvtss_f32(m)
}

impl Pre {
    /// The slab test of child `j` against every lane ([`slab`]).
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn child(&self, n: &Node8, j: usize, t_max: __m256) -> (u32, __m256) {
        slab(&self.planes, n, j, &self.org, &self.inv, t_max)
    }
}

/// The slab test of child `j` against eight rays (origins `org`, inverse directions `inv` in
/// lanes), as `RayAvx::hit_m256` does it for one ray and eight children: lanes whose ray hits
/// the box within its `t_max`, and their entries.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn slab(
    pl: &Planes,
    n: &Node8,
    j: usize,
    org: &[__m256; 3],
    inv: &[__m256; 3],
    t_max: __m256,
) -> (u32, __m256) {
    let p = &n.planes;
    let b = |k: usize| _mm256_set1_ps(p[k][j]);
    let tx0 = _mm256_mul_ps(_mm256_sub_ps(b(pl.near[0]), org[0]), inv[0]);
    let ty0 = _mm256_mul_ps(_mm256_sub_ps(b(pl.near[1]), org[1]), inv[1]);
    let tz0 = _mm256_mul_ps(_mm256_sub_ps(b(pl.near[2]), org[2]), inv[2]);
    let tx1 = _mm256_mul_ps(_mm256_sub_ps(b(pl.far[0]), org[0]), inv[0]);
    let ty1 = _mm256_mul_ps(_mm256_sub_ps(b(pl.far[1]), org[1]), inv[1]);
    let tz1 = _mm256_mul_ps(_mm256_sub_ps(b(pl.far[2]), org[2]), inv[2]);
    // NaN-dropping order: the accumulator is always the second operand.
    let lo = _mm256_max_ps(tx0, _mm256_max_ps(ty0, _mm256_max_ps(tz0, pl.t_min)));
    let hi = _mm256_min_ps(
        tx1,
        _mm256_min_ps(ty1, _mm256_min_ps(tz1, _mm256_set1_ps(f32::INFINITY))),
    );
    let hi = _mm256_min_ps(_mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)), t_max);
    let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
    (mask, lo)
}

/// Closest hit of the rays `lanes` of `rays` (bit `i` for `rays[i]`) with
/// `t_min < t < t_max[i]`: `leaf(lanes, first, count, t_max)` tests slots `first..first + count`
/// for each ray of `lanes` and lowers its `t_max`; other lanes of `t_max` must be left alone.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT (this is compiled for them).
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_packet8<F>(
    nodes: &[Node8],
    rays: &[Ray; PACKET],
    lanes: u32,
    t_min: f32,
    t_max: &mut [f32; PACKET],
    mut leaf: F,
) where
    F: FnMut(u32, u32, u32, &mut [f32; PACKET]),
{
    let lanes = lanes & ((1 << PACKET) - 1);
    // Sign bits of the inverse directions, as `RayScalar::new` reads them (`1 / -0 = -inf`).
    let inv = [0, 1, 2].map(|a| {
        let d: [f32; PACKET] = std::array::from_fn(|i| rays[i].dir[a]);
        // SAFETY: `d` holds PACKET = 8 floats.
        _mm256_div_ps(_mm256_set1_ps(1.0), unsafe { _mm256_loadu_ps(d.as_ptr()) })
    });
    let sign = inv.map(|v| _mm256_movemask_ps(v) as u32);
    let octant = |i: u32| (0..3).fold(0, |o, a| o | (sign[a] >> i & 1) << a);
    let org = [0, 1, 2].map(|a| {
        let o: [f32; PACKET] = std::array::from_fn(|i| rays[i].origin[a]);
        // SAFETY: as above.
        unsafe { _mm256_loadu_ps(o.as_ptr()) }
    });
    let mut rest = lanes;
    while rest != 0 {
        let oct = octant(rest.trailing_zeros());
        let class = (0..PACKET as u32)
            .filter(|&i| rest >> i & 1 == 1 && octant(i) == oct)
            .fold(0, |m, i| m | 1 << i);
        rest &= !class;
        let neg = |a: usize| oct >> a & 1 == 1;
        let pre = Pre {
            org,
            inv,
            planes: Planes {
                near: [0, 1, 2].map(|a| plane(a, neg(a))),
                far: [0, 1, 2].map(|a| plane(a, !neg(a))),
                t_min: _mm256_set1_ps(t_min),
            },
            frustum: frustum(&org, &inv, class),
        };
        // SAFETY: AVX2, the caller's contract.
        unsafe { class_loop(nodes, rays, &pre, class, t_min, t_max, &mut leaf) };
    }
}

/// The class's frustum (see [`Pre::frustum`]), or `None`.
#[target_feature(enable = "avx2,popcnt")]
fn frustum(org: &[__m256; 3], inv: &[__m256; 3], class: u32) -> Option<Frustum> {
    let m = lane_mask(class);
    let first = class.trailing_zeros() as usize;
    let (mut o, mut lo, mut hi) = ([0f32; 3], [0f32; 3], [0f32; 3]);
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let inf = _mm256_set1_ps(f32::INFINITY);
    for a in 0..3 {
        let mut v = [0f32; 8];
        // SAFETY: `v` holds 8 floats.
        unsafe { _mm256_storeu_ps(v.as_mut_ptr(), org[a]) };
        o[a] = v[first];
        let same = _mm256_cmp_ps::<_CMP_EQ_OQ>(org[a], _mm256_set1_ps(o[a]));
        let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(inv[a], abs), inf);
        let ok = _mm256_and_ps(same, finite);
        if _mm256_movemask_ps(_mm256_and_ps(ok, m)) as u32 != class {
            return None;
        }
        lo[a] = hmin(_mm256_blendv_ps(inf, inv[a], m));
        hi[a] = hmax(_mm256_blendv_ps(
            _mm256_set1_ps(f32::NEG_INFINITY),
            inv[a],
            m,
        ));
    }
    let b = |v: [f32; 3]| v.map(|x| _mm256_set1_ps(x));
    Some(Frustum {
        org: b(o),
        inv_lo: b(lo),
        inv_hi: b(hi),
    })
}

/// Finishes the subtree `code` for each ray of `lanes` on its own.
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn singles<F>(
    nodes: &[Node8],
    code: u32,
    rays: &[Ray; PACKET],
    lanes: u32,
    t_min: f32,
    t_max: &mut [f32; PACKET],
    leaf: &mut F,
) where
    F: FnMut(u32, u32, u32, &mut [f32; PACKET]),
{
    let mut m = lanes;
    while m != 0 {
        let i = m.trailing_zeros() as usize;
        m &= m - 1;
        let t0 = t_max[i];
        let t = {
            let tm = &mut *t_max;
            let one = |first: u32, count: u32, t: &mut f32| {
                tm[i] = *t;
                leaf_packet(leaf, 1 << i, first, count, tm);
                *t = tm[i];
            };
            // SAFETY: AVX2.
            unsafe { closest_loop::<8, RayAvx, _>(nodes, code, &rays[i], t_min, t0, one) }
        };
        t_max[i] = t;
    }
}

/// The walk of one sign class (module docs).
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn class_loop<F>(
    nodes: &[Node8],
    rays: &[Ray; PACKET],
    pre: &Pre,
    class: u32,
    t_min: f32,
    t_max: &mut [f32; PACKET],
    leaf: &mut F,
) where
    F: FnMut(u32, u32, u32, &mut [f32; PACKET]),
{
    if class.count_ones() <= SINGLE {
        // SAFETY: AVX2.
        unsafe { singles(nodes, 0, rays, class, t_min, t_max, leaf) };
        return;
    }
    // SAFETY: `t_max` holds PACKET = 8 floats (here and below).
    let mut tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
    let mut stack = [MaybeUninit::<Entry>::uninit(); STACK];
    let mut sp = 0usize;
    let (mut cur, mut act) = (0u32, class);
    loop {
        if is_leaf(cur) {
            if cur != EMPTY {
                let (first, count) = leaf_range(cur);
                // SAFETY: as above.
                unsafe { _mm256_storeu_ps(t_max.as_mut_ptr(), tfar) };
                leaf_packet(leaf, act, first, count, t_max);
                tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
            }
        } else if act.count_ones() <= SINGLE {
            unsafe { _mm256_storeu_ps(t_max.as_mut_ptr(), tfar) };
            // SAFETY: AVX2.
            unsafe { singles(nodes, cur, rays, act, t_min, t_max, leaf) };
            tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
        } else {
            let node = &nodes[cur as usize];
            let base = sp;
            let inf = _mm256_set1_ps(f32::INFINITY);
            // Children some ray may hit, and their frustum entries (the sort keys).
            let (mut cand, keys) = match &pre.frustum {
                Some(f) => {
                    let t = hmax(_mm256_blendv_ps(
                        _mm256_set1_ps(f32::NEG_INFINITY),
                        tfar,
                        lane_mask(act),
                    ));
                    let (m, lo) = f.children(&pre.planes, node, t);
                    let mut k = [0f32; 8];
                    // SAFETY: `k` holds 8 floats.
                    unsafe { _mm256_storeu_ps(k.as_mut_ptr(), lo) };
                    (m, Some(k))
                }
                None => (0xff, None),
            };
            while cand != 0 {
                let j = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let code = node.child[j];
                if code == EMPTY {
                    continue;
                }
                // An inner child that passes the frustum is entered with all the active rays
                // and its frustum entry for each; leaves get the per-ray test.
                let (m, lo) = match &keys {
                    Some(k) if !is_leaf(code) => (act, _mm256_set1_ps(k[j])),
                    _ => pre.child(node, j, tfar),
                };
                let m = m & act;
                if m == 0 {
                    continue;
                }
                let key = match &keys {
                    Some(k) => k[j],
                    None => hmin(_mm256_blendv_ps(inf, lo, lane_mask(m))),
                };
                let e = Entry {
                    tn: lo,
                    code,
                    lanes: m,
                    key,
                };
                // Insertion sort onto the stack, farthest lowest (as the single-ray loop).
                let mut k = sp;
                // SAFETY: entries in `base..sp` were written in this loop.
                while k > base && unsafe { stack[k - 1].assume_init_ref().key } < key {
                    stack[k] = stack[k - 1];
                    k -= 1;
                }
                stack[k] = MaybeUninit::new(e);
                sp += 1;
            }
            if sp > base {
                sp -= 1;
                // SAFETY: written just above.
                let e = unsafe { stack[sp].assume_init() };
                cur = e.code;
                act = e.lanes;
                continue;
            }
        }
        // Pop the nearest pending entry with a lane that can still find a closer hit.
        loop {
            if sp == 0 {
                // SAFETY: as above.
                unsafe { _mm256_storeu_ps(t_max.as_mut_ptr(), tfar) };
                return;
            }
            sp -= 1;
            // SAFETY: entries below `sp` were all written by the pushes above.
            let e = unsafe { stack[sp].assume_init() };
            let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(e.tn, tfar)) as u32 & e.lanes;
            if m != 0 {
                cur = e.code;
                act = m;
                break;
            }
        }
    }
}

/// A pending child of the wide walk ([`closest_packets8`]): its code, the lanes that entered
/// its parent, its frustum entry (the sort key, a lower bound of every lane's entry), and for a
/// leaf where its box is (node `node`, slot `slot`), whose per-ray test waits until it is popped.
#[derive(Clone, Copy)]
struct Wide {
    lanes: u64,
    key: f32,
    code: u32,
    node: u32,
    slot: u32,
}

/// [`leaf_packet`] for the wide walk.
#[inline(never)]
#[target_feature(enable = "avx2,popcnt")]
fn leaf_packets<const K: usize, F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K])>(
    leaf: &mut F,
    lanes: u64,
    first: u32,
    count: u32,
    t_max: &mut [[f32; PACKET]; K],
) {
    leaf(lanes, first, count, t_max)
}

/// Lane `l` of `rays[r]` for the bit `i = 8 r + l` of a wide mask.
#[inline(always)]
fn split(i: u32) -> (usize, usize) {
    (i as usize / PACKET, i as usize % PACKET)
}

/// The wide mask's byte of register `r`.
#[inline(always)]
fn byte(lanes: u64, r: usize) -> u32 {
    (lanes >> (PACKET * r)) as u32 & 0xff
}

/// Closest hits of `K` packets of rays traced as one packet of `8 K` rays (bit `8 r + l` of
/// `lanes` for `rays[r][l]`; the ray caster's samples of one block of pixels): as
/// [`closest_packet8`], with one frustum test per node for all of them, so that several
/// sub-pixel samples of the same pixels pay the inner nodes about once. A class whose rays do
/// not share their origin, or have a zero direction component, is traced packet by packet with
/// [`closest_packet8`]. The per-ray test of a leaf child is made when it is popped, with the
/// lanes' `t_max` of that moment (the single-ray test at push followed by the pop cull is the
/// same condition), so pending entries hold no per-lane distances.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT (this is compiled for them).
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_packets8<const K: usize, F>(
    nodes: &[Node8],
    rays: &[[Ray; PACKET]; K],
    lanes: u64,
    t_min: f32,
    t_max: &mut [[f32; PACKET]; K],
    mut leaf: F,
) where
    F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K]),
{
    const { assert!(K >= 1 && K * PACKET <= 64) };
    let lanes = if K * PACKET == 64 {
        lanes
    } else {
        lanes & ((1u64 << (K * PACKET)) - 1)
    };
    let load = |v: [f32; PACKET]| {
        // SAFETY: `v` holds PACKET = 8 floats.
        unsafe { _mm256_loadu_ps(v.as_ptr()) }
    };
    let org: [[__m256; 3]; K] = std::array::from_fn(|r| {
        [0, 1, 2].map(|a| load(std::array::from_fn(|i| rays[r][i].origin[a])))
    });
    let inv: [[__m256; 3]; K] = std::array::from_fn(|r| {
        [0, 1, 2].map(|a| {
            let d = load(std::array::from_fn(|i| rays[r][i].dir[a]));
            _mm256_div_ps(_mm256_set1_ps(1.0), d)
        })
    });
    let sign: [[u32; 3]; K] = std::array::from_fn(|r| inv[r].map(|v| _mm256_movemask_ps(v) as u32));
    let mut rest = lanes;
    while rest != 0 {
        let (r0, l0) = split(rest.trailing_zeros());
        let oct = (0..3).fold(0, |o, a| o | (sign[r0][a] >> l0 & 1) << a);
        let class = (0..K).fold(0u64, |m, r| {
            let sel = |a: usize| {
                if oct >> a & 1 == 1 {
                    sign[r][a]
                } else {
                    !sign[r][a]
                }
            };
            m | ((sel(0) & sel(1) & sel(2) & 0xff) as u64) << (PACKET * r)
        }) & rest;
        rest &= !class;
        let neg = |a: usize| oct >> a & 1 == 1;
        let planes = Planes {
            near: [0, 1, 2].map(|a| plane(a, neg(a))),
            far: [0, 1, 2].map(|a| plane(a, !neg(a))),
            t_min: _mm256_set1_ps(t_min),
        };
        match wide_frustum(rays[r0][l0].origin, &org, &inv, class) {
            // SAFETY: AVX2, the caller's contract.
            Some(f) => unsafe {
                wide_loop(
                    nodes, rays, &inv, &f, &planes, class, t_min, t_max, &mut leaf,
                )
            },
            None => {
                for r in 0..K {
                    let b = byte(class, r);
                    if b == 0 {
                        continue;
                    }
                    let mut tr = t_max[r];
                    let tm = &mut *t_max;
                    let one = |m: u32, first: u32, count: u32, t: &mut [f32; PACKET]| {
                        tm[r] = *t;
                        leaf_packets(&mut leaf, (m as u64) << (PACKET * r), first, count, tm);
                        *t = tm[r];
                    };
                    // SAFETY: AVX2.
                    unsafe { closest_packet8(nodes, &rays[r], b, t_min, &mut tr, one) };
                    t_max[r] = tr;
                }
            }
        }
    }
}

/// The frustum of the lanes `class` of `K` packets (see [`Pre::frustum`]): `None` unless they
/// all start at `o` and no direction component is zero.
#[target_feature(enable = "avx2,popcnt")]
fn wide_frustum<const K: usize>(
    o: gtubes_math::Vec3,
    org: &[[__m256; 3]; K],
    inv: &[[__m256; 3]; K],
    class: u64,
) -> Option<Frustum> {
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let inf = _mm256_set1_ps(f32::INFINITY);
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for r in 0..K {
        let b = byte(class, r);
        if b == 0 {
            continue;
        }
        let m = lane_mask(b);
        for a in 0..3 {
            let same = _mm256_cmp_ps::<_CMP_EQ_OQ>(org[r][a], _mm256_set1_ps(o[a]));
            let finite = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(inv[r][a], abs), inf);
            if _mm256_movemask_ps(_mm256_and_ps(_mm256_and_ps(same, finite), m)) as u32 != b {
                return None;
            }
            lo[a] = lo[a].min(hmin(_mm256_blendv_ps(inf, inv[r][a], m)));
            hi[a] = hi[a].max(hmax(_mm256_blendv_ps(
                _mm256_set1_ps(f32::NEG_INFINITY),
                inv[r][a],
                m,
            )));
        }
    }
    let b = |v: [f32; 3]| v.map(|x| _mm256_set1_ps(x));
    Some(Frustum {
        org: b([o.x, o.y, o.z]),
        inv_lo: b(lo),
        inv_hi: b(hi),
    })
}

/// The walk of one class of the wide packet, whose rays share the frustum `f`.
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
#[allow(clippy::too_many_arguments)]
unsafe fn wide_loop<const K: usize, F>(
    nodes: &[Node8],
    rays: &[[Ray; PACKET]; K],
    inv: &[[__m256; 3]; K],
    f: &Frustum,
    planes: &Planes,
    class: u64,
    t_min: f32,
    t_max: &mut [[f32; PACKET]; K],
    leaf: &mut F,
) where
    F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K]),
{
    // SAFETY (loads and stores of `t_max` rows): each holds PACKET = 8 floats.
    let load = |t: &[[f32; PACKET]; K]| -> [__m256; K] {
        std::array::from_fn(|r| unsafe { _mm256_loadu_ps(t[r].as_ptr()) })
    };
    let store = |t: &mut [[f32; PACKET]; K], v: &[__m256; K]| {
        for r in 0..K {
            unsafe { _mm256_storeu_ps(t[r].as_mut_ptr(), v[r]) };
        }
    };
    let mut tfar = load(t_max);
    let mut stack = [MaybeUninit::<Wide>::uninit(); STACK];
    let mut sp = 0usize;
    let mut cur = Wide {
        lanes: class,
        key: f32::NEG_INFINITY,
        code: 0,
        node: 0,
        slot: 0,
    };
    loop {
        let act = cur.lanes;
        if is_leaf(cur.code) {
            // The per-ray test of the leaf's box, with the lanes' current `t_max`.
            let n = &nodes[cur.node as usize];
            let mut m = 0u64;
            for r in 0..K {
                let b = byte(act, r);
                if b != 0 {
                    let (h, _) = slab(planes, n, cur.slot as usize, &f.org, &inv[r], tfar[r]);
                    m |= ((h & b) as u64) << (PACKET * r);
                }
            }
            if m != 0 {
                let (first, count) = leaf_range(cur.code);
                store(t_max, &tfar);
                leaf_packets(leaf, m, first, count, t_max);
                tfar = load(t_max);
            }
        } else if act.count_ones() <= SINGLE {
            store(t_max, &tfar);
            // SAFETY: AVX2.
            unsafe { wide_singles(nodes, cur.code, rays, act, t_min, t_max, leaf) };
            tfar = load(t_max);
        } else {
            let node = &nodes[cur.code as usize];
            let neg = _mm256_set1_ps(f32::NEG_INFINITY);
            let mut tv = neg;
            for (r, t) in tfar.iter().enumerate() {
                tv = _mm256_max_ps(tv, _mm256_blendv_ps(neg, *t, lane_mask(byte(act, r))));
            }
            let (mut cand, lo) = f.children(planes, node, hmax(tv));
            let mut keys = [0f32; 8];
            // SAFETY: `keys` holds 8 floats.
            unsafe { _mm256_storeu_ps(keys.as_mut_ptr(), lo) };
            let base = sp;
            while cand != 0 {
                let j = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let code = node.child[j];
                if code == EMPTY {
                    continue;
                }
                let e = Wide {
                    lanes: act,
                    key: keys[j],
                    code,
                    node: cur.code,
                    slot: j as u32,
                };
                // Insertion sort onto the stack, farthest lowest (as the single-ray loop).
                let mut k = sp;
                // SAFETY: entries in `base..sp` were written in this loop.
                while k > base && unsafe { stack[k - 1].assume_init_ref().key } < e.key {
                    stack[k] = stack[k - 1];
                    k -= 1;
                }
                stack[k] = MaybeUninit::new(e);
                sp += 1;
            }
        }
        // Pop the nearest pending entry with a lane whose `t_max` reaches its frustum entry.
        loop {
            if sp == 0 {
                store(t_max, &tfar);
                return;
            }
            sp -= 1;
            // SAFETY: entries below `sp` were all written by the pushes above.
            let e = unsafe { stack[sp].assume_init() };
            let key = _mm256_set1_ps(e.key);
            let mut m = 0u64;
            for (r, t) in tfar.iter().enumerate() {
                let le = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(key, *t)) as u64;
                m |= le << (PACKET * r);
            }
            let m = m & e.lanes;
            if m != 0 {
                cur = Wide { lanes: m, ..e };
                break;
            }
        }
    }
}

/// [`singles`] for the wide packet: finishes the subtree `code` for each ray of `lanes`.
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
unsafe fn wide_singles<const K: usize, F>(
    nodes: &[Node8],
    code: u32,
    rays: &[[Ray; PACKET]; K],
    lanes: u64,
    t_min: f32,
    t_max: &mut [[f32; PACKET]; K],
    leaf: &mut F,
) where
    F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K]),
{
    let mut m = lanes;
    while m != 0 {
        let i = m.trailing_zeros();
        m &= m - 1;
        let (r, l) = split(i);
        let t0 = t_max[r][l];
        let t = {
            let tm = &mut *t_max;
            let one = |first: u32, count: u32, t: &mut f32| {
                tm[r][l] = *t;
                leaf_packets(leaf, 1 << i, first, count, tm);
                *t = tm[r][l];
            };
            // SAFETY: AVX2.
            unsafe { closest_loop::<8, RayAvx, _>(nodes, code, &rays[r][l], t_min, t0, one) }
        };
        t_max[r][l] = t;
    }
}

#[cfg(test)]
mod tests {
    use crate::{BuildOptions, Bvh, PACKET};
    use gtubes_math::{Aabb, Ray, Vec3};
    use gtubes_testkit::Rng;

    /// 4000 random short segments' boxes in `[-1, 1]^3`.
    fn segments(rng: &mut Rng) -> Vec<Aabb> {
        (0..4000)
            .map(|_| {
                let p = rng.vec3();
                let q = p + 0.05 * rng.vec3();
                Aabb::new(p.min(q), p.max(q))
            })
            .collect()
    }

    /// The tree over `prims` (8- or 4-wide) and the boxes in its slot order.
    fn tree(prims: &[Aabb], wide8: bool) -> (Bvh, Vec<Aabb>) {
        let opts = BuildOptions {
            wide8,
            ..BuildOptions::default()
        };
        let bvh = Bvh::build(prims, &opts);
        let slot = bvh.order().iter().map(|&i| prims[i as usize]).collect();
        (bvh, slot)
    }

    /// Nearest (slot, t) of a ray over the slot-ordered boxes, through the single-ray loop.
    fn single(bvh: &Bvh, slot: &[Aabb], ray: &Ray) -> Option<(u32, f32)> {
        let mut best = None;
        bvh.closest(ray, 0.0, f32::INFINITY, |first, count, t_max| {
            for s in first..first + count {
                if let Some((t, _)) = slot[s as usize].intersect(ray, *t_max) {
                    *t_max = t;
                    best = Some((s, t));
                }
            }
        });
        best
    }

    /// Every ray of a packet gets the single-ray nearest hit, with shared and separate origins,
    /// tight and wide spreads, mixed direction signs, zero direction components and partial
    /// packets, for 8-wide trees (the packet traversal) and 4-wide ones (one ray at a time);
    /// lanes outside the packet are never shown a leaf.
    #[test]
    fn packets_find_the_single_ray_hits() {
        let mut rng = Rng::new(5);
        let prims = segments(&mut rng);
        for wide8 in [true, false] {
            let (bvh, slot) = tree(&prims, wide8);
            let (mut hits, mut leaf_calls) = (0, 0);
            for it in 0..600 {
                let eye = rng.vec3() * 3.0;
                let view = (rng.vec3() * 0.3 - eye).normalize();
                let spread = [0.002, 0.03, 0.4][it % 3];
                let rays: [Ray; PACKET] = std::array::from_fn(|i| {
                    let mut d = view + spread * rng.vec3();
                    if it % 7 == 0 && i % 2 == 0 {
                        d.x = 0.0;
                    }
                    if it % 11 == 0 && i == 3 {
                        d.y = -0.0;
                    }
                    let o = if it % 5 == 0 {
                        eye + 0.01 * rng.vec3()
                    } else {
                        eye
                    };
                    Ray::new(o, d.normalize_or(Vec3::Z))
                });
                let lanes = if it % 4 == 0 {
                    rng.below(256) as u32
                } else {
                    0xff
                };
                let mut t_max = [f32::INFINITY; PACKET];
                let mut best = [None; PACKET];
                bvh.closest_packet(&rays, lanes, 0.0, &mut t_max, |m, first, count, t| {
                    leaf_calls += 1;
                    assert_eq!(m & !lanes, 0, "a lane outside the packet");
                    for (i, ray) in rays.iter().enumerate() {
                        if m >> i & 1 == 0 {
                            continue;
                        }
                        for s in first..first + count {
                            if let Some((th, _)) = slot[s as usize].intersect(ray, t[i]) {
                                t[i] = th;
                                best[i] = Some((s, th));
                            }
                        }
                    }
                });
                for (i, ray) in rays.iter().enumerate() {
                    if lanes >> i & 1 == 0 {
                        assert_eq!((best[i], t_max[i]), (None, f32::INFINITY));
                        continue;
                    }
                    let want = single(&bvh, &slot, ray);
                    assert_eq!(
                        best[i].map(|b| b.1),
                        want.map(|b| b.1),
                        "packet {it} ray {i}"
                    );
                    assert_eq!(t_max[i], want.map_or(f32::INFINITY, |b| b.1));
                    hits += want.is_some() as u32;
                }
            }
            assert!(hits > 1000 && leaf_calls > 1000, "{hits} hits: rays miss");
        }
    }

    /// [`Bvh::closest_packets`] of 2 and 8 packets as one: every ray gets the single-ray
    /// nearest hit, with shared origins (the frustum walk, tight and wide spreads, mixed signs,
    /// partial and empty registers) and separate ones or zero direction components (packet by
    /// packet); lanes outside `lanes` are never shown a leaf; 4-wide trees ray by ray.
    #[test]
    fn wide_packets_find_the_single_ray_hits() {
        fn check<const K: usize>(bvh: &Bvh, slot: &[Aabb], rng: &mut Rng, it: usize) -> u32 {
            let eye = rng.vec3() * 3.0;
            let view = (rng.vec3() * 0.3 - eye).normalize();
            let spread = [0.001, 0.02, 0.3][it % 3];
            let rays: [[Ray; PACKET]; K] = std::array::from_fn(|r| {
                std::array::from_fn(|i| {
                    let mut d = view + spread * rng.vec3();
                    if it.is_multiple_of(7) && (i + r).is_multiple_of(3) {
                        d.z = 0.0;
                    }
                    let o = if it.is_multiple_of(5) && r == K - 1 {
                        eye + 0.01 * rng.vec3()
                    } else {
                        eye
                    };
                    Ray::new(o, d.normalize_or(Vec3::X))
                })
            });
            let all = if K == 8 {
                u64::MAX
            } else {
                (1u64 << (8 * K)) - 1
            };
            let lanes = match it % 4 {
                0 => ((rng.below(1 << 32) as u64) << 32 | rng.below(1 << 32) as u64) & all,
                1 => all & !0xff00,
                _ => all,
            };
            let mut t_max = [[f32::INFINITY; PACKET]; K];
            let mut best = [[None; PACKET]; K];
            bvh.closest_packets(&rays, lanes, 0.0, &mut t_max, |m, first, count, t| {
                assert_eq!(m & !lanes, 0, "a lane outside the packet");
                for b in 0..8 * K {
                    let (r, i) = (b / PACKET, b % PACKET);
                    if m >> b & 1 == 0 {
                        continue;
                    }
                    for s in first..first + count {
                        if let Some((th, _)) = slot[s as usize].intersect(&rays[r][i], t[r][i]) {
                            t[r][i] = th;
                            best[r][i] = Some((s, th));
                        }
                    }
                }
            });
            let mut hits = 0;
            for b in 0..8 * K {
                let (r, i) = (b / PACKET, b % PACKET);
                if lanes >> b & 1 == 0 {
                    assert_eq!((best[r][i], t_max[r][i]), (None, f32::INFINITY));
                    continue;
                }
                let want = single(bvh, slot, &rays[r][i]);
                assert_eq!(best[r][i].map(|b| b.1), want.map(|b| b.1), "{it} {r} {i}");
                assert_eq!(t_max[r][i], want.map_or(f32::INFINITY, |b| b.1));
                hits += want.is_some() as u32;
            }
            hits
        }
        let mut rng = Rng::new(9);
        let prims = segments(&mut rng);
        for wide8 in [true, false] {
            let (bvh, slot) = tree(&prims, wide8);
            let mut hits = 0;
            for it in 0..300 {
                hits += check::<2>(&bvh, &slot, &mut rng, it);
                hits += check::<8>(&bvh, &slot, &mut rng, it);
            }
            assert!(hits > 5000, "{hits} hits: rays miss");
        }
    }
}
