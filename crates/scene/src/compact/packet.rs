//! Closest hit for a packet of [`PACKET`] coherent rays (a 4 × 2 block of primary rays) through
//! the quantized tree together: the walk of `gtubes-bvh`'s `packet.rs` (sign classes, a frustum
//! test of each node's eight children, per-ray tests at leaf children only, nearest child first,
//! per-lane culling of popped entries, subtrees entered with one ray finished by the single-ray
//! loop), over [`QNode`]s.
//!
//! A visited node's 48 planes are decoded once into `f32` ([`QNode::planes_avx2`], the same
//! `origin + q · 2^e` as the single-ray test, so the same conservative boxes), and the decoded
//! rows are then tested exactly as the `f32` walk tests a `Node8`'s rows: the decode is paid once
//! per node visit of the packet instead of once per ray, and each leaf's spheres are decoded once
//! for all its active rays (the caller's closure). The argument that every ray gets its
//! single-ray nearest hit is the `f32` walk's: every box on the path to a ray's nearest hit
//! contains the hit point, and the tests (frustum and per-ray) are conservative for the decoded
//! box, so that leaf is shown to the ray at a `t_max` not below the hit.
//!
//! Not shared with `gtubes-bvh`'s walk: its nodes hold `f32` rows and 32-bit child codes, these
//! decoded rows and two child bases (slots up to 2^32, so a child is an index and a count).

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use gtubes_bvh::PACKET;
use gtubes_math::Ray;

use super::qnode::{Child, Planes, QNode, FAR_SCALE};
use super::traverse::{closest_loop, ROOT, STACK};

/// A pending child: the active lanes' entry distances, the child, the lanes and the smallest
/// entry (the sort key).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Entry {
    tn: __m256,
    child: Child,
    lanes: u32,
    key: f32,
}

/// Per-class constants (as `gtubes-bvh`'s `packet.rs`).
struct Pre {
    org: [__m256; 3],
    inv: [__m256; 3],
    near: [usize; 3],
    far: [usize; 3],
    t_min: __m256,
    frustum: Option<Frustum>,
}

struct Frustum {
    org: [__m256; 3],
    inv_lo: [__m256; 3],
    inv_hi: [__m256; 3],
}

#[inline(never)]
#[target_feature(enable = "avx2,popcnt")]
fn leaf_packet<F: FnMut(u32, u32, u32, &mut [f32; PACKET])>(
    leaf: &mut F,
    lanes: u32,
    c: Child,
    t_max: &mut [f32; PACKET],
) {
    leaf(lanes, c.index, c.count, t_max)
}

#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn hmin(v: __m256) -> f32 {
    let m = _mm_min_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_min_ss(m, _mm_shuffle_ps::<1>(m, m));
    _mm_cvtss_f32(m)
}

#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn hmax(v: __m256) -> f32 {
    let m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_max_ss(m, _mm_shuffle_ps::<1>(m, m));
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
    /// Children some ray of the class may hit and their smallest possible entries, in one pass
    /// over the eight decoded children (`gtubes-bvh`'s `Frustum::children`).
    ///
    /// Always inlined, into the walks compiled for AVX2 (as `RayQ::hit_avx2`): with
    /// `#[inline]` alone LLVM kept it out of the wide walk, a call per visited node.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[inline(always)]
    unsafe fn children(&self, pre: &Pre, p: &Planes, t_max: f32) -> (u32, __m256) {
        // SAFETY (every intrinsic): the caller's contract.
        unsafe {
            // Macros, not closures: the bodies must be compiled with the caller's AVX2.
            // `Planes` is 32-aligned with 32-byte rows, plane indices below 6.
            macro_rules! ld {
                ($k:expr) => {
                    _mm256_load_ps(p.0[$k].as_ptr())
                };
            }
            macro_rules! near {
                ($a:expr) => {{
                    let d = _mm256_sub_ps(ld!(pre.near[$a]), self.org[$a]);
                    _mm256_min_ps(
                        _mm256_mul_ps(d, self.inv_lo[$a]),
                        _mm256_mul_ps(d, self.inv_hi[$a]),
                    )
                }};
            }
            macro_rules! far {
                ($a:expr) => {{
                    let d = _mm256_sub_ps(ld!(pre.far[$a]), self.org[$a]);
                    _mm256_max_ps(
                        _mm256_mul_ps(d, self.inv_lo[$a]),
                        _mm256_mul_ps(d, self.inv_hi[$a]),
                    )
                }};
            }
            let lo = _mm256_max_ps(
                near!(0),
                _mm256_max_ps(near!(1), _mm256_max_ps(near!(2), pre.t_min)),
            );
            let hi = _mm256_min_ps(far!(0), _mm256_min_ps(far!(1), far!(2)));
            let hi = _mm256_min_ps(
                _mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)),
                _mm256_set1_ps(t_max),
            );
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
            (mask, lo)
        }
    }
}

impl Pre {
    /// The slab test of decoded child `j` against every lane: the single-ray quantized test's
    /// operations (`RayQ::hit_avx2`) on the same decoded planes, lane by lane.
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn child(&self, p: &Planes, j: usize, t_max: __m256) -> (u32, __m256) {
        slab(self, &rows(p, j), &self.org, &self.inv, t_max)
    }
}

/// Child `j`'s six decoded planes (`[min_x, max_x, min_y, max_y, min_z, max_z]`).
#[inline(always)]
fn rows(p: &Planes, j: usize) -> [f32; 6] {
    [0, 1, 2, 3, 4, 5].map(|k| p.0[k][j])
}

/// The slab test of one decoded box (`rows`) against eight rays (origins `org`, inverse
/// directions `inv` in lanes; the plane choice and `t_min` of `pre`): the single-ray quantized
/// test's operations (`RayQ::hit_avx2`), lane by lane. Lanes whose ray hits the box within its
/// `t_max`, and their entries.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn slab(
    pre: &Pre,
    rows: &[f32; 6],
    org: &[__m256; 3],
    inv: &[__m256; 3],
    t_max: __m256,
) -> (u32, __m256) {
    let b = |k: usize| _mm256_set1_ps(rows[k]);
    let tx0 = _mm256_mul_ps(_mm256_sub_ps(b(pre.near[0]), org[0]), inv[0]);
    let ty0 = _mm256_mul_ps(_mm256_sub_ps(b(pre.near[1]), org[1]), inv[1]);
    let tz0 = _mm256_mul_ps(_mm256_sub_ps(b(pre.near[2]), org[2]), inv[2]);
    let tx1 = _mm256_mul_ps(_mm256_sub_ps(b(pre.far[0]), org[0]), inv[0]);
    let ty1 = _mm256_mul_ps(_mm256_sub_ps(b(pre.far[1]), org[1]), inv[1]);
    let tz1 = _mm256_mul_ps(_mm256_sub_ps(b(pre.far[2]), org[2]), inv[2]);
    let lo = _mm256_max_ps(tx0, _mm256_max_ps(ty0, _mm256_max_ps(tz0, pre.t_min)));
    let hi = _mm256_min_ps(
        tx1,
        _mm256_min_ps(ty1, _mm256_min_ps(tz1, _mm256_set1_ps(f32::INFINITY))),
    );
    let hi = _mm256_min_ps(_mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)), t_max);
    let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
    (mask, lo)
}

/// The class's frustum, when its rays share their origin and no direction component is zero.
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

/// Closest hit of the rays `lanes` of `rays` with `t_min < t < t_max[i]`:
/// `leaf(lanes, first, count, t_max)` tests slots `first..first + count` for each ray of
/// `lanes` and lowers its `t_max`, leaving the other lanes alone (as `Bvh::closest_packet`).
///
/// # Safety
/// The CPU must have AVX2 and POPCNT.
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_packet<F>(
    nodes: &[QNode],
    rays: &[Ray; PACKET],
    lanes: u32,
    t_min: f32,
    t_max: &mut [f32; PACKET],
    mut leaf: F,
) where
    F: FnMut(u32, u32, u32, &mut [f32; PACKET]),
{
    if nodes.is_empty() {
        return;
    }
    let lanes = lanes & ((1 << PACKET) - 1);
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
        // Plane rows: 2 a + 0 the min, 2 a + 1 the max (as `RayQ::new` picks them).
        let neg = |a: usize| usize::from(oct >> a & 1 == 1);
        let pre = Pre {
            org,
            inv,
            near: [0, 1, 2].map(|a| 2 * a + neg(a)),
            far: [0, 1, 2].map(|a| 2 * a + 1 - neg(a)),
            t_min: _mm256_set1_ps(t_min),
            frustum: frustum(&org, &inv, class),
        };
        class_loop(nodes, rays, &pre, class, t_min, t_max, &mut leaf);
    }
}

/// Finishes the subtree `start` for each ray of `lanes` on its own.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn singles<F>(
    nodes: &[QNode],
    start: Child,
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
        let tm = &mut *t_max;
        let one = |first: u32, count: u32, t: &mut f32| {
            tm[i] = *t;
            leaf_packet(
                leaf,
                1 << i,
                Child {
                    index: first,
                    count,
                },
                tm,
            );
            *t = tm[i];
        };
        let t = closest_loop::<true, _>(nodes, start, &rays[i], t_min, t0, one);
        t_max[i] = t;
    }
}

/// The walk of one sign class.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn class_loop<F>(
    nodes: &[QNode],
    rays: &[Ray; PACKET],
    pre: &Pre,
    class: u32,
    t_min: f32,
    t_max: &mut [f32; PACKET],
    leaf: &mut F,
) where
    F: FnMut(u32, u32, u32, &mut [f32; PACKET]),
{
    if class.count_ones() <= 1 {
        singles(nodes, ROOT, rays, class, t_min, t_max, leaf);
        return;
    }
    // SAFETY: `t_max` holds PACKET = 8 floats (here and below).
    let mut tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
    let mut stack = [MaybeUninit::<Entry>::uninit(); STACK];
    let mut sp = 0usize;
    let (mut cur, mut act) = (ROOT, class);
    let inf = _mm256_set1_ps(f32::INFINITY);
    loop {
        if cur.count > 0 {
            // SAFETY: as above.
            unsafe { _mm256_storeu_ps(t_max.as_mut_ptr(), tfar) };
            leaf_packet(leaf, act, cur, t_max);
            tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
        } else if act.count_ones() <= 1 {
            unsafe { _mm256_storeu_ps(t_max.as_mut_ptr(), tfar) };
            singles(nodes, cur, rays, act, t_min, t_max, leaf);
            tfar = unsafe { _mm256_loadu_ps(t_max.as_ptr()) };
        } else {
            let node = &nodes[cur.index as usize];
            // SAFETY: AVX2 (this function's).
            let planes = unsafe { node.planes_avx2() };
            let base = sp;
            let (mut cand, keys) = match &pre.frustum {
                Some(f) => {
                    let t = hmax(_mm256_blendv_ps(
                        _mm256_set1_ps(f32::NEG_INFINITY),
                        tfar,
                        lane_mask(act),
                    ));
                    // SAFETY: AVX2 (this function's).
                    let (m, lo) = unsafe { f.children(pre, &planes, t) };
                    let mut k = [0f32; 8];
                    // SAFETY: `k` holds 8 floats.
                    unsafe { _mm256_storeu_ps(k.as_mut_ptr(), lo) };
                    (m, Some(k))
                }
                None => (0xff, None),
            };
            cand &= node.live();
            while cand != 0 {
                let j = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let child = node.child(j);
                let (m, lo) = match &keys {
                    Some(k) if child.count == 0 => (act, _mm256_set1_ps(k[j])),
                    _ => pre.child(&planes, j, tfar),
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
                    child,
                    lanes: m,
                    key,
                };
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
                cur = e.child;
                act = e.lanes;
                continue;
            }
        }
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
                cur = e.child;
                act = m;
                break;
            }
        }
    }
}

/// A pending child of the wide walk: its lanes, its frustum entry (the sort key and the pop
/// cull) and, for a leaf, its six decoded planes, for the per-ray test made when it is popped.
#[derive(Clone, Copy)]
struct Wide {
    lanes: u64,
    key: f32,
    child: Child,
    rows: [f32; 6],
}

/// [`leaf_packet`] for the wide walk.
#[inline(never)]
#[target_feature(enable = "avx2,popcnt")]
fn leaf_packets<const K: usize, F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K])>(
    leaf: &mut F,
    lanes: u64,
    c: Child,
    t_max: &mut [[f32; PACKET]; K],
) {
    leaf(lanes, c.index, c.count, t_max)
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

/// Closest hits of `K` packets traced as one packet of `8 K` rays (bit `8 r + l` of `lanes`
/// for `rays[r][l]`; the ray caster's 4 × 4 centre rays or a block's samples): the walk of
/// `gtubes-bvh`'s `closest_packets8` over [`QNode`]s. A class whose rays share their origin
/// walks the frustum of all of them, so a node's planes are decoded and tested once for up to
/// 64 rays, and a leaf's spheres decoded once for all its rays (the caller's closure);
/// pending entries hold the frustum entry (a lower bound of each lane's, so the pop cull is
/// safe) and a leaf child's decoded box, whose per-ray test ([`slab`], the single-ray test's
/// operations) is made when it is popped, with the lanes' `t_max` of that moment. Other
/// classes go packet by packet through [`closest_packet`]. Every ray gets its single-ray
/// nearest hit (the argument of the module docs).
///
/// # Safety
/// The CPU must have AVX2 and POPCNT.
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_packets<const K: usize, F>(
    nodes: &[QNode],
    rays: &[[Ray; PACKET]; K],
    lanes: u64,
    t_min: f32,
    t_max: &mut [[f32; PACKET]; K],
    mut leaf: F,
) where
    F: FnMut(u64, u32, u32, &mut [[f32; PACKET]; K]),
{
    const { assert!(K >= 1 && K * PACKET <= 64) };
    if nodes.is_empty() {
        return;
    }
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
        let neg = |a: usize| usize::from(oct >> a & 1 == 1);
        let pre = Pre {
            org: org[r0],
            inv: inv[r0],
            near: [0, 1, 2].map(|a| 2 * a + neg(a)),
            far: [0, 1, 2].map(|a| 2 * a + 1 - neg(a)),
            t_min: _mm256_set1_ps(t_min),
            frustum: wide_frustum(rays[r0][l0].origin, &org, &inv, class),
        };
        match &pre.frustum {
            Some(f) => wide_loop(
                nodes, rays, &org, &inv, f, &pre, class, t_min, t_max, &mut leaf,
            ),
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
                        let c = Child {
                            index: first,
                            count,
                        };
                        leaf_packets(&mut leaf, u64::from(m) << (PACKET * r), c, tm);
                        *t = tm[r];
                    };
                    // SAFETY: AVX2 (this function's).
                    unsafe { closest_packet(nodes, &rays[r], b, t_min, &mut tr, one) };
                    t_max[r] = tr;
                }
            }
        }
    }
}

/// The frustum of the lanes `class` of `K` packets: `None` unless they all start at `o` and no
/// direction component is zero (as [`frustum`] for one packet).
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

/// The walk of one class of the wide packet, whose rays share the frustum `f` (`pre` gives
/// the plane choice and `t_min`).
#[inline]
#[target_feature(enable = "avx2,popcnt")]
#[allow(clippy::too_many_arguments)]
fn wide_loop<const K: usize, F>(
    nodes: &[QNode],
    rays: &[[Ray; PACKET]; K],
    org: &[[__m256; 3]; K],
    inv: &[[__m256; 3]; K],
    f: &Frustum,
    pre: &Pre,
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
        child: ROOT,
        rows: [0.0; 6],
    };
    // How far apart the rays' directions are (largest per-axis range): at entry distance `t`
    // the packet's rays are up to `t · spread` apart.
    let spread = {
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let mut m = class;
        while m != 0 {
            let (r, l) = split(m.trailing_zeros());
            m &= m - 1;
            for a in 0..3 {
                lo[a] = lo[a].min(rays[r][l].dir[a]);
                hi[a] = hi[a].max(rays[r][l].dir[a]);
            }
        }
        (0..3).map(|a| hi[a] - lo[a]).fold(0.0f32, f32::max)
    };
    loop {
        // The per-ray test of the entry's box, with the lanes' current `t_max`: always for a
        // leaf, and for a node smaller than the packet's width where its box begins. The
        // frustum keeps every lane of the packets, so where the boxes are smaller than the
        // packet (a sparse scene seen from afar) most of its rays miss most of the boxes the
        // frustum meets and would walk their subtrees for nothing; where they are larger (the
        // dense views) nearly every ray hits them and the test would cost without culling.
        let small = || {
            let extent = (cur.rows[1] - cur.rows[0])
                .max(cur.rows[3] - cur.rows[2])
                .max(cur.rows[5] - cur.rows[4]);
            extent < cur.key * spread
        };
        let act = if cur.child.count == 0 && (cur.child.index == ROOT.index || !small()) {
            cur.lanes
        } else {
            let mut m = 0u64;
            for r in 0..K {
                let b = byte(cur.lanes, r);
                if b != 0 {
                    let (h, _) = slab(pre, &cur.rows, &org[r], &inv[r], tfar[r]);
                    m |= u64::from(h & b) << (PACKET * r);
                }
            }
            m
        };
        if act == 0 {
        } else if cur.child.count > 0 {
            store(t_max, &tfar);
            leaf_packets(leaf, act, cur.child, t_max);
            tfar = load(t_max);
        } else if act.count_ones() <= 1 {
            store(t_max, &tfar);
            wide_singles(nodes, cur.child, rays, act, t_min, t_max, leaf);
            tfar = load(t_max);
        } else {
            let node = &nodes[cur.child.index as usize];
            // SAFETY: AVX2 (this function's).
            let planes = unsafe { node.planes_avx2() };
            let neg = _mm256_set1_ps(f32::NEG_INFINITY);
            let mut tv = neg;
            for (r, t) in tfar.iter().enumerate() {
                tv = _mm256_max_ps(tv, _mm256_blendv_ps(neg, *t, lane_mask(byte(act, r))));
            }
            // SAFETY: AVX2 (this function's).
            let (cand, lo) = unsafe { f.children(pre, &planes, hmax(tv)) };
            let mut cand = cand & node.live();
            let mut keys = [0f32; 8];
            // SAFETY: `keys` holds 8 floats.
            unsafe { _mm256_storeu_ps(keys.as_mut_ptr(), lo) };
            let base = sp;
            while cand != 0 {
                let j = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let child = node.child(j);
                let e = Wide {
                    lanes: act,
                    key: keys[j],
                    child,
                    rows: rows(&planes, j),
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

/// [`singles`] for the wide packet: finishes the subtree `start` for each ray of `lanes`.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn wide_singles<const K: usize, F>(
    nodes: &[QNode],
    start: Child,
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
        let tm = &mut *t_max;
        let one = |first: u32, count: u32, t: &mut f32| {
            tm[r][l] = *t;
            let c = Child {
                index: first,
                count,
            };
            leaf_packets(leaf, 1 << i, c, tm);
            *t = tm[r][l];
        };
        let t = closest_loop::<true, _>(nodes, start, &rays[r][l], t_min, t0, one);
        t_max[r][l] = t;
    }
}
