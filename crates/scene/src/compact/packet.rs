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
fn leaf_packet<F: FnMut(u32, u32, u32, &mut [f32; PACKET])>(
    leaf: &mut F,
    lanes: u32,
    c: Child,
    t_max: &mut [f32; PACKET],
) {
    leaf(lanes, c.index, c.count, t_max)
}

#[inline]
#[target_feature(enable = "avx2")]
fn hmin(v: __m256) -> f32 {
    let m = _mm_min_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_min_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_min_ss(m, _mm_shuffle_ps::<1>(m, m));
    _mm_cvtss_f32(m)
}

#[inline]
#[target_feature(enable = "avx2")]
fn hmax(v: __m256) -> f32 {
    let m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
    let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
    let m = _mm_max_ss(m, _mm_shuffle_ps::<1>(m, m));
    _mm_cvtss_f32(m)
}

/// All-ones in the lanes of `bits`.
#[inline]
#[target_feature(enable = "avx2")]
fn lane_mask(bits: u32) -> __m256 {
    let one = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    let b = _mm256_and_si256(_mm256_set1_epi32(bits as i32), one);
    _mm256_castsi256_ps(_mm256_cmpeq_epi32(b, one))
}

impl Frustum {
    /// Children some ray of the class may hit and their smallest possible entries, in one pass
    /// over the eight decoded children (`gtubes-bvh`'s `Frustum::children`).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn children(&self, pre: &Pre, p: &Planes, t_max: f32) -> (u32, __m256) {
        // SAFETY: `Planes` is 32-aligned with 32-byte rows, plane indices below 6.
        let ld = |k: usize| unsafe { _mm256_load_ps(p.0[k].as_ptr()) };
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

impl Pre {
    /// The slab test of decoded child `j` against every lane: the single-ray quantized test's
    /// operations (`RayQ::hit_avx2`) on the same decoded planes, lane by lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn child(&self, p: &Planes, j: usize, t_max: __m256) -> (u32, __m256) {
        let b = |k: usize| _mm256_set1_ps(p.0[k][j]);
        let tx0 = _mm256_mul_ps(_mm256_sub_ps(b(self.near[0]), self.org[0]), self.inv[0]);
        let ty0 = _mm256_mul_ps(_mm256_sub_ps(b(self.near[1]), self.org[1]), self.inv[1]);
        let tz0 = _mm256_mul_ps(_mm256_sub_ps(b(self.near[2]), self.org[2]), self.inv[2]);
        let tx1 = _mm256_mul_ps(_mm256_sub_ps(b(self.far[0]), self.org[0]), self.inv[0]);
        let ty1 = _mm256_mul_ps(_mm256_sub_ps(b(self.far[1]), self.org[1]), self.inv[1]);
        let tz1 = _mm256_mul_ps(_mm256_sub_ps(b(self.far[2]), self.org[2]), self.inv[2]);
        let lo = _mm256_max_ps(tx0, _mm256_max_ps(ty0, _mm256_max_ps(tz0, self.t_min)));
        let hi = _mm256_min_ps(
            tx1,
            _mm256_min_ps(ty1, _mm256_min_ps(tz1, _mm256_set1_ps(f32::INFINITY))),
        );
        let hi = _mm256_min_ps(_mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)), t_max);
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
        (mask, lo)
    }
}

/// The class's frustum, when its rays share their origin and no direction component is zero.
#[target_feature(enable = "avx2")]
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
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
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
#[target_feature(enable = "avx2")]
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
#[target_feature(enable = "avx2")]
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
                    let (m, lo) = f.children(pre, &planes, t);
                    let mut k = [0f32; 8];
                    // SAFETY: `k` holds 8 floats.
                    unsafe { _mm256_storeu_ps(k.as_mut_ptr(), lo) };
                    (m, Some(k))
                }
                None => (0xff, None),
            };
            cand &= u32::from(node.live);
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
