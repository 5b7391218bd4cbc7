//! The 4-wide slab test: one ray against the four child boxes of a [`Node4`].
//!
//! For each axis the ray enters the slab at `(near - o) / d` and leaves at `(far - o) / d`, where
//! `near` is the min plane when `d >= 0` and the max plane otherwise; choosing the planes once per
//! ray removes the per-box `min`/`max` swap (Williams et al. 2005). The box is hit when
//! `max(t_near_x, t_near_y, t_near_z, t_min) <= min(t_far_x, t_far_y, t_far_z, t_max)`.
//!
//! Robustness (Ize 2013, "Robust BVH Ray Traversal"; pbrt-v4 `Bounds3::IntersectP`): the three
//! roundings in `(far - o) * (1/d)` can shrink the exit distance below the true one, which loses
//! thin tubes whose box the ray only grazes. Scaling the far distance by `1 + 2 gamma(3)`, with
//! `gamma(n) = n eps / (1 - n eps)`, makes the test conservative.
//!
//! Zero direction components: `1/d` is `±inf`, and `(plane - o) * inf` is `±inf` or, for an
//! origin exactly on the plane, NaN. The reductions are written so that NaN lanes drop out
//! (`minps`/`maxps` return the second operand when either is NaN, and `f32::min`/`max` ignore NaN),
//! which treats a ray lying in a slab's boundary plane as inside it.
//!
//! The 8-wide variant ([`avx`]) runs the same operations on a `Node8` with 256-bit AVX; the
//! traversal that calls it is compiled for AVX2 and chosen at run time (`Bvh::build`), so the
//! shipped binary needs only x86-64 baseline (or any other target) and uses AVX2 where it exists.

use crate::node::{plane, Node4};
use gtubes_math::Ray;

/// `1 + 2 gamma(3)` for `f32` (eps = 2^-24).
pub(crate) const FAR_SCALE: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// One ray's slab test against every child box of a `W`-wide node, in one instruction set: the
/// part of traversal that differs between widths. The loops in `traverse.rs` (and the leaf
/// tests of `packet.rs`) are written once over this trait and monomorphised per width, as Embree's
/// `BVHNIntersector1<N>` is one template for every `N`.
///
/// # Safety
///
/// The methods are `unsafe` because an implementation may be compiled for an instruction set the
/// baseline target lacks (AVX2 for [`avx::RayAvx`]): callers must only call them, and construct
/// `Self`, on a CPU that has it. The loop wrappers guarantee that by being compiled with the same
/// `#[target_feature]` and by being reached only after run-time detection (`Bvh::build`).
pub(crate) trait SlabTest<const W: usize>: Copy {
    /// The node this test reads.
    type Node;
    /// Entry distances as the test holds them (a register for AVX); turned into an array with
    /// [`SlabTest::dists`] only where the loop needs single lanes.
    type Dist: Copy;

    /// Per-ray constants: origin, inverse direction, near/far planes, `t_min` broadcast.
    unsafe fn new(ray: &Ray, t_min: f32) -> Self;

    /// Hit mask (bit `i` for child `i`) and entry distances.
    unsafe fn hit(&self, n: &Self::Node, t_max: f32) -> (u32, Self::Dist);

    /// Hit mask, entry distances and (conservative, clipped to `t_max`) exit distances.
    unsafe fn hit_range(&self, n: &Self::Node, t_max: f32) -> (u32, [f32; W], [f32; W]);

    /// The entry distances as an array.
    unsafe fn dists(d: Self::Dist) -> [f32; W];

    /// The node's child codes.
    fn children(n: &Self::Node) -> &[u32; W];
}

/// Per-ray constants for the portable test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayScalar {
    org: [f32; 3],
    inv: [f32; 3],
    near: [usize; 3],
    far: [usize; 3],
    t_min: f32,
}

impl RayScalar {
    pub(crate) fn new(ray: &Ray, t_min: f32) -> Self {
        let inv = ray.dir.recip().to_array();
        let neg = |a: usize| inv[a].is_sign_negative();
        RayScalar {
            org: ray.origin.to_array(),
            inv,
            near: [0, 1, 2].map(|a| plane(a, neg(a))),
            far: [0, 1, 2].map(|a| plane(a, !neg(a))),
            t_min,
        }
    }

    /// Hit mask, entry and exit distances for the boxes of any width, lane by lane.
    #[inline(always)]
    fn range<const W: usize>(
        &self,
        planes: &[[f32; W]; 6],
        t_max: f32,
    ) -> (u32, [f32; W], [f32; W]) {
        let mut mask = 0;
        let mut tn = [0f32; W];
        let mut tf = [0f32; W];
        for i in 0..W {
            let (mut lo, mut hi) = (self.t_min, f32::INFINITY);
            for a in 0..3 {
                lo = lo.max((planes[self.near[a]][i] - self.org[a]) * self.inv[a]);
                hi = hi.min((planes[self.far[a]][i] - self.org[a]) * self.inv[a]);
            }
            let hi = (hi * FAR_SCALE).min(t_max);
            tn[i] = lo;
            tf[i] = hi;
            mask |= ((lo <= hi) as u32) << i;
        }
        (mask, tn, tf)
    }
}

/// The portable test of 4-wide nodes (the traversal off x86-64; on x86-64 the tests run the
/// loops with it against SSE).
impl SlabTest<4> for RayScalar {
    type Node = Node4;
    type Dist = [f32; 4];
    #[inline(always)]
    unsafe fn new(ray: &Ray, t_min: f32) -> Self {
        RayScalar::new(ray, t_min)
    }
    #[inline(always)]
    unsafe fn hit(&self, n: &Node4, t_max: f32) -> (u32, [f32; 4]) {
        let (mask, lo, _) = self.range(&n.planes, t_max);
        (mask, lo)
    }
    #[inline(always)]
    unsafe fn hit_range(&self, n: &Node4, t_max: f32) -> (u32, [f32; 4], [f32; 4]) {
        self.range(&n.planes, t_max)
    }
    #[inline(always)]
    unsafe fn dists(d: [f32; 4]) -> [f32; 4] {
        d
    }
    #[inline(always)]
    fn children(n: &Node4) -> &[u32; 4] {
        &n.child
    }
}

/// The portable test of 8-wide nodes: only the tests use it, as the reference for AVX.
#[cfg(test)]
impl SlabTest<8> for RayScalar {
    type Node = crate::node::Node8;
    type Dist = [f32; 8];
    unsafe fn new(ray: &Ray, t_min: f32) -> Self {
        RayScalar::new(ray, t_min)
    }
    unsafe fn hit(&self, n: &Self::Node, t_max: f32) -> (u32, [f32; 8]) {
        let (mask, lo, _) = self.range(&n.planes, t_max);
        (mask, lo)
    }
    unsafe fn hit_range(&self, n: &Self::Node, t_max: f32) -> (u32, [f32; 8], [f32; 8]) {
        self.range(&n.planes, t_max)
    }
    unsafe fn dists(d: [f32; 8]) -> [f32; 8] {
        d
    }
    fn children(n: &Self::Node) -> &[u32; 8] {
        &n.child
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod sse {
    use super::*;
    use std::arch::x86_64::*;

    /// Per-ray constants broadcast to all four lanes.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct RaySse {
        org: [__m128; 3],
        inv: [__m128; 3],
        near: [usize; 3],
        far: [usize; 3],
        t_min: __m128,
    }

    /// SSE2 is part of the x86-64 baseline, so nothing here needs detection.
    impl SlabTest<4> for RaySse {
        type Node = Node4;
        type Dist = [f32; 4];

        #[inline(always)]
        unsafe fn new(ray: &Ray, t_min: f32) -> Self {
            let s = RayScalar::new(ray, t_min);
            RaySse {
                org: s.org.map(|v| _mm_set1_ps(v)),
                inv: s.inv.map(|v| _mm_set1_ps(v)),
                near: s.near,
                far: s.far,
                t_min: _mm_set1_ps(t_min),
            }
        }

        #[inline(always)]
        unsafe fn hit(&self, n: &Node4, t_max: f32) -> (u32, [f32; 4]) {
            let (mask, lo, _) = self.hit_range(n, t_max);
            (mask, lo)
        }

        #[inline(always)]
        unsafe fn hit_range(&self, n: &Node4, t_max: f32) -> (u32, [f32; 4], [f32; 4]) {
            // `Node4` is 16-aligned and each plane row is 16 bytes at a 16-byte offset, and the
            // plane indices are below 6, so the aligned loads are in bounds and aligned.
            let p = n.planes.as_ptr() as *const f32;
            let ld = |k: usize| _mm_load_ps(p.add(4 * k));
            let tx0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[0]), self.org[0]), self.inv[0]);
            let ty0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[1]), self.org[1]), self.inv[1]);
            let tz0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[2]), self.org[2]), self.inv[2]);
            let tx1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[0]), self.org[0]), self.inv[0]);
            let ty1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[1]), self.org[1]), self.inv[1]);
            let tz1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[2]), self.org[2]), self.inv[2]);
            // NaN-dropping order: the accumulator is always the second operand.
            let lo = _mm_max_ps(tx0, _mm_max_ps(ty0, _mm_max_ps(tz0, self.t_min)));
            let hi = _mm_min_ps(
                tx1,
                _mm_min_ps(ty1, _mm_min_ps(tz1, _mm_set1_ps(f32::INFINITY))),
            );
            let hi = _mm_min_ps(_mm_mul_ps(hi, _mm_set1_ps(FAR_SCALE)), _mm_set1_ps(t_max));
            let mask = _mm_movemask_ps(_mm_cmple_ps(lo, hi)) as u32;
            let mut tn = [0f32; 4];
            let mut tf = [0f32; 4];
            _mm_storeu_ps(tn.as_mut_ptr(), lo);
            _mm_storeu_ps(tf.as_mut_ptr(), hi);
            (mask, tn, tf)
        }

        #[inline(always)]
        unsafe fn dists(d: [f32; 4]) -> [f32; 4] {
            d
        }

        #[inline(always)]
        fn children(n: &Node4) -> &[u32; 4] {
            &n.child
        }
    }
}

/// The 8-wide test of a [`crate::node::Node8`] with AVX (the traversal that uses it is compiled
/// for AVX2). It performs exactly the operations of the scalar test in the same order, lane by
/// lane, so the two agree bit for bit (tested). FMA is not used: `fma(p, inv, -o inv)` rounds
/// differently from `(p - o) inv`, which the far scaling's error bound assumes.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx {
    use super::*;
    use crate::node::Node8;
    use std::arch::x86_64::*;

    /// Per-ray constants broadcast to all eight lanes.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct RayAvx {
        org: [__m256; 3],
        inv: [__m256; 3],
        near: [usize; 3],
        far: [usize; 3],
        t_min: __m256,
    }

    /// Every method is compiled for AVX2: callers must have detected it (see [`SlabTest`]).
    impl SlabTest<8> for RayAvx {
        type Node = Node8;
        type Dist = __m256;

        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn new(ray: &Ray, t_min: f32) -> Self {
            let s = RayScalar::new(ray, t_min);
            RayAvx {
                org: [
                    _mm256_set1_ps(s.org[0]),
                    _mm256_set1_ps(s.org[1]),
                    _mm256_set1_ps(s.org[2]),
                ],
                inv: [
                    _mm256_set1_ps(s.inv[0]),
                    _mm256_set1_ps(s.inv[1]),
                    _mm256_set1_ps(s.inv[2]),
                ],
                near: s.near,
                far: s.far,
                t_min: _mm256_set1_ps(t_min),
            }
        }

        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn hit(&self, n: &Node8, t_max: f32) -> (u32, __m256) {
            let (mask, lo, _) = self.hit_m256(n, t_max);
            (mask, lo)
        }

        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn hit_range(&self, n: &Node8, t_max: f32) -> (u32, [f32; 8], [f32; 8]) {
            let (mask, lo, hi) = self.hit_m256(n, t_max);
            let (mut tn, mut tf) = ([0f32; 8], [0f32; 8]);
            // Both arrays hold 8 floats; the stores are unaligned.
            _mm256_storeu_ps(tn.as_mut_ptr(), lo);
            _mm256_storeu_ps(tf.as_mut_ptr(), hi);
            (mask, tn, tf)
        }

        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn dists(d: __m256) -> [f32; 8] {
            let mut tn = [0f32; 8];
            // `tn` holds 8 floats; the store is unaligned.
            _mm256_storeu_ps(tn.as_mut_ptr(), d);
            tn
        }

        #[inline(always)]
        fn children(n: &Node8) -> &[u32; 8] {
            &n.child
        }
    }

    impl RayAvx {
        /// Hit mask, entry and (conservative, clipped) exit distances, in registers.
        #[inline]
        #[target_feature(enable = "avx2")]
        fn hit_m256(&self, n: &Node8, t_max: f32) -> (u32, __m256, __m256) {
            let p = n.planes.as_ptr() as *const f32;
            // SAFETY: `Node8` is 32-aligned and each plane row is 32 bytes at a 32-byte offset,
            // and the plane indices are below 6, so the aligned loads are in bounds and aligned.
            let (nx, ny, nz, fx, fy, fz) = unsafe {
                (
                    _mm256_load_ps(p.add(8 * self.near[0])),
                    _mm256_load_ps(p.add(8 * self.near[1])),
                    _mm256_load_ps(p.add(8 * self.near[2])),
                    _mm256_load_ps(p.add(8 * self.far[0])),
                    _mm256_load_ps(p.add(8 * self.far[1])),
                    _mm256_load_ps(p.add(8 * self.far[2])),
                )
            };
            let tx0 = _mm256_mul_ps(_mm256_sub_ps(nx, self.org[0]), self.inv[0]);
            let ty0 = _mm256_mul_ps(_mm256_sub_ps(ny, self.org[1]), self.inv[1]);
            let tz0 = _mm256_mul_ps(_mm256_sub_ps(nz, self.org[2]), self.inv[2]);
            let tx1 = _mm256_mul_ps(_mm256_sub_ps(fx, self.org[0]), self.inv[0]);
            let ty1 = _mm256_mul_ps(_mm256_sub_ps(fy, self.org[1]), self.inv[1]);
            let tz1 = _mm256_mul_ps(_mm256_sub_ps(fz, self.org[2]), self.inv[2]);
            // NaN-dropping order: the accumulator is always the second operand.
            let lo = _mm256_max_ps(tx0, _mm256_max_ps(ty0, _mm256_max_ps(tz0, self.t_min)));
            let hi = _mm256_min_ps(
                tx1,
                _mm256_min_ps(ty1, _mm256_min_ps(tz1, _mm256_set1_ps(f32::INFINITY))),
            );
            let hi = _mm256_min_ps(
                _mm256_mul_ps(hi, _mm256_set1_ps(FAR_SCALE)),
                _mm256_set1_ps(t_max),
            );
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(lo, hi)) as u32;
            (mask, lo, hi)
        }
    }
}

/// The 4-wide slab test traversal uses: SSE on x86-64, the portable loop elsewhere.
#[cfg(target_arch = "x86_64")]
pub(crate) type RayPre = sse::RaySse;
/// The 4-wide slab test traversal uses: SSE on x86-64, the portable loop elsewhere.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) type RayPre = RayScalar;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::{Node8, WideNode};
    use gtubes_math::{Aabb, Vec3};
    use gtubes_testkit::Rng;

    /// A random ray: some axis-parallel (zero components of either sign), some starting on a
    /// plane of `on_plane`.
    fn ray(rng: &mut Rng, it: i32, on_plane: f32) -> Ray {
        let mut d = rng.vec3();
        if it % 4 == 0 {
            d.x = 0.0;
        }
        if it % 8 == 0 {
            d.y = -0.0;
        }
        if d.length() == 0.0 {
            d = Vec3::Z;
        }
        let mut o = rng.vec3() * 2.0;
        if it % 5 == 0 {
            o.x = on_plane;
        }
        Ray::new(o, d)
    }

    #[test]
    fn sse_and_scalar_agree() {
        let mut rng = Rng::new(7);
        for it in 0..20_000 {
            let mut node = Node4::UNUSED;
            for i in 0..3 {
                let (a, b) = (rng.vec3(), rng.vec3());
                node.set(i, &Aabb::new(a.min(b), a.max(b)), 0);
            }
            // Some boxes are flat, some rays axis-parallel or starting on a box plane.
            if it % 3 == 0 {
                node.planes[1][0] = node.planes[0][0];
            }
            let ray = ray(&mut rng, it, node.planes[0][1]);
            // SAFETY: both tests need only the x86-64 baseline (or none).
            let (s, v) = unsafe {
                let s = <RayScalar as SlabTest<4>>::new(&ray, 0.0);
                let v = <RayPre as SlabTest<4>>::new(&ray, 0.0);
                (
                    SlabTest::<4>::hit_range(&s, &node, 10.0),
                    v.hit_range(&node, 10.0),
                )
            };
            assert_eq!(s.0, v.0, "ray {ray:?}");
            for i in 0..4 {
                if s.0 >> i & 1 == 1 {
                    assert_eq!((s.1[i], s.2[i]), (v.1[i], v.2[i]));
                }
            }
            assert_eq!(s.0 & 8, 0, "unused slot hit");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_and_scalar_agree() {
        if !is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = Rng::new(11);
        for it in 0..20_000 {
            let mut node = Node8::UNUSED;
            let used = 1 + it % 8;
            for i in 0..used {
                let (a, c) = (rng.vec3(), rng.vec3());
                let mut b = Aabb::new(a.min(c), a.max(c));
                if it % 3 == 0 && i == 0 {
                    b.max.x = b.min.x;
                }
                node.set_planes(i, &b.min.to_array(), &b.max.to_array(), 0);
            }
            let ray = ray(&mut rng, it as i32, node.planes[0][0]);
            // SAFETY: AVX2 was detected above.
            let (s, v, (vm, vd)) = unsafe {
                let s = <RayScalar as SlabTest<8>>::new(&ray, 0.0);
                let v = avx::RayAvx::new(&ray, 0.0);
                let (m, d) = v.hit(&node, 10.0);
                (
                    SlabTest::<8>::hit_range(&s, &node, 10.0),
                    v.hit_range(&node, 10.0),
                    (m, avx::RayAvx::dists(d)),
                )
            };
            assert_eq!(s.0, v.0, "ray {ray:?}");
            assert_eq!((vm, vd), (v.0, v.1));
            assert_eq!(s.0 >> used, 0, "unused slot hit");
            for i in 0..8 {
                if s.0 >> i & 1 == 1 {
                    assert_eq!((s.1[i], s.2[i]), (v.1[i], v.2[i]), "ray {ray:?} child {i}");
                }
            }
        }
    }

    #[test]
    fn grazing_thin_box_is_hit() {
        // A box of zero thickness in y, ray along its surface.
        let mut node = Node4::UNUSED;
        node.set(
            0,
            &Aabb::new(Vec3::new(-1.0, 0.5, -1.0), Vec3::new(1.0, 0.5, 1.0)),
            0,
        );
        let ray = Ray::new(Vec3::new(-3.0, 0.5, 0.0), Vec3::X);
        // SAFETY: baseline tests only.
        unsafe {
            let v = <RayPre as SlabTest<4>>::new(&ray, 0.0);
            assert_eq!(v.hit(&node, f32::INFINITY).0, 1);
            let s = <RayScalar as SlabTest<4>>::new(&ray, 0.0);
            assert_eq!(SlabTest::<4>::hit(&s, &node, f32::INFINITY).0, 1);
        }
    }
}
