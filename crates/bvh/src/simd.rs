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

#[cfg(test)]
use crate::node::WideNode;
use crate::node::{plane, Node4};
use gtubes_math::Ray;

/// `1 + 2 gamma(3)` for `f32` (eps = 2^-24).
pub(crate) const FAR_SCALE: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Per-ray constants for the portable test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayScalar {
    org: [f32; 3],
    inv: [f32; 3],
    near: [usize; 3],
    far: [usize; 3],
}

impl RayScalar {
    pub(crate) fn new(ray: &Ray) -> Self {
        let inv = ray.dir.recip().to_array();
        let neg = |a: usize| inv[a].is_sign_negative();
        RayScalar {
            org: ray.origin.to_array(),
            inv,
            near: [0, 1, 2].map(|a| plane(a, neg(a))),
            far: [0, 1, 2].map(|a| plane(a, !neg(a))),
        }
    }

    /// Hit mask (bit `i` for child `i`) and entry distances.
    #[inline(always)]
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    pub(crate) fn hit(&self, n: &Node4, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
        let (mask, lo, _) = self.hit_range(n, t_min, t_max);
        (mask, lo)
    }

    /// Hit mask, entry distances and (conservative, clipped to `t_max`) exit distances.
    #[inline(always)]
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    pub(crate) fn hit_range(&self, n: &Node4, t_min: f32, t_max: f32) -> (u32, [f32; 4], [f32; 4]) {
        let mut mask = 0;
        let mut tn = [0f32; 4];
        let mut tf = [0f32; 4];
        for i in 0..4 {
            let (mut lo, mut hi) = (t_min, f32::INFINITY);
            for a in 0..3 {
                lo = lo.max((n.planes[self.near[a]][i] - self.org[a]) * self.inv[a]);
                hi = hi.min((n.planes[self.far[a]][i] - self.org[a]) * self.inv[a]);
            }
            let hi = (hi * FAR_SCALE).min(t_max);
            tn[i] = lo;
            tf[i] = hi;
            mask |= ((lo <= hi) as u32) << i;
        }
        (mask, tn, tf)
    }
}

#[cfg(target_arch = "x86_64")]
mod sse {
    use super::*;
    use std::arch::x86_64::*;

    /// Per-ray constants broadcast to all four lanes.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct RaySse {
        org: [__m128; 3],
        inv: [__m128; 3],
        near: [usize; 3],
        far: [usize; 3],
    }

    impl RaySse {
        pub(crate) fn new(ray: &Ray) -> Self {
            let s = RayScalar::new(ray);
            // SAFETY: SSE2 is part of the x86-64 baseline.
            unsafe {
                RaySse {
                    org: s.org.map(|v| _mm_set1_ps(v)),
                    inv: s.inv.map(|v| _mm_set1_ps(v)),
                    near: s.near,
                    far: s.far,
                }
            }
        }

        /// Same contract as [`RayScalar::hit`].
        #[inline(always)]
        pub(crate) fn hit(&self, n: &Node4, t_min: f32, t_max: f32) -> (u32, [f32; 4]) {
            let (mask, lo, _) = self.hit_range(n, t_min, t_max);
            (mask, lo)
        }

        /// Same contract as [`RayScalar::hit_range`].
        #[inline(always)]
        pub(crate) fn hit_range(
            &self,
            n: &Node4,
            t_min: f32,
            t_max: f32,
        ) -> (u32, [f32; 4], [f32; 4]) {
            // SAFETY: SSE2 is baseline on x86-64; `Node4` is 16-aligned and each plane row is
            // 16 bytes at a 16-byte offset, so the aligned loads are in bounds and aligned.
            unsafe {
                let p = n.planes.as_ptr() as *const f32;
                let ld = |k: usize| _mm_load_ps(p.add(4 * k));
                let tx0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[0]), self.org[0]), self.inv[0]);
                let ty0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[1]), self.org[1]), self.inv[1]);
                let tz0 = _mm_mul_ps(_mm_sub_ps(ld(self.near[2]), self.org[2]), self.inv[2]);
                let tx1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[0]), self.org[0]), self.inv[0]);
                let ty1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[1]), self.org[1]), self.inv[1]);
                let tz1 = _mm_mul_ps(_mm_sub_ps(ld(self.far[2]), self.org[2]), self.inv[2]);
                // NaN-dropping order: the accumulator is always the second operand.
                let lo = _mm_max_ps(tx0, _mm_max_ps(ty0, _mm_max_ps(tz0, _mm_set1_ps(t_min))));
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
        }
    }
}

/// The 8-wide test of a [`crate::node::Node8`] with AVX (the traversal that uses it is compiled
/// for AVX2). It performs exactly the operations of [`RayScalar::hit`] in the same order, lane by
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
    }

    impl RayAvx {
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) fn new(ray: &Ray) -> Self {
            let s = RayScalar::new(ray);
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
            }
        }

        /// Hit mask (bit `i` for child `i`) and entry distances; `t_min` broadcast.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) fn hit(&self, n: &Node8, t_min: __m256, t_max: f32) -> (u32, __m256) {
            let (mask, lo, _) = self.hit_range(n, t_min, t_max);
            (mask, lo)
        }

        /// Hit mask, entry and (conservative, clipped) exit distances.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) fn hit_range(
            &self,
            n: &Node8,
            t_min: __m256,
            t_max: f32,
        ) -> (u32, __m256, __m256) {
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
            let lo = _mm256_max_ps(tx0, _mm256_max_ps(ty0, _mm256_max_ps(tz0, t_min)));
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

/// The slab test traversal uses: SSE on x86-64, the portable loop elsewhere.
#[cfg(target_arch = "x86_64")]
pub(crate) type RayPre = sse::RaySse;
/// The slab test traversal uses: SSE on x86-64, the portable loop elsewhere.
#[cfg(not(target_arch = "x86_64"))]
pub(crate) type RayPre = RayScalar;

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::{Aabb, Vec3};

    struct Rng(u64);
    impl Rng {
        fn f(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32) / (1u64 << 24) as f32 * 2.0 - 1.0
        }
        fn v(&mut self) -> Vec3 {
            Vec3::new(self.f(), self.f(), self.f())
        }
    }

    #[test]
    fn sse_and_scalar_agree() {
        let mut rng = Rng(7);
        for it in 0..20_000 {
            let mut node = Node4::UNUSED;
            for i in 0..3 {
                let (a, b) = (rng.v(), rng.v());
                node.set(i, &Aabb::new(a.min(b), a.max(b)), 0);
            }
            // Some boxes are flat, some rays axis-parallel or starting on a box plane.
            if it % 3 == 0 {
                node.planes[1][0] = node.planes[0][0];
            }
            let mut d = rng.v();
            if it % 4 == 0 {
                d.x = 0.0;
            }
            if it % 8 == 0 {
                d.y = -0.0;
            }
            if d.length() == 0.0 {
                d = Vec3::Z;
            }
            let mut o = rng.v() * 2.0;
            if it % 5 == 0 {
                o.x = node.planes[0][1];
            }
            let ray = Ray::new(o, d);
            let s = RayScalar::new(&ray).hit(&node, 0.0, 10.0);
            let v = RayPre::new(&ray).hit(&node, 0.0, 10.0);
            assert_eq!(s.0, v.0, "ray {ray:?}");
            for i in 0..4 {
                if s.0 >> i & 1 == 1 {
                    assert_eq!(s.1[i], v.1[i]);
                }
            }
            assert_eq!(s.0 & 8, 0, "unused slot hit");
        }
    }

    /// The portable reference for one box: the same operations as [`RayScalar::hit`].
    #[cfg(target_arch = "x86_64")]
    fn scalar_box(s: &RayScalar, b: &Aabb, t_min: f32, t_max: f32) -> (bool, f32) {
        let mut n = Node4::UNUSED;
        n.set(0, b, 0);
        let (m, t) = s.hit(&n, t_min, t_max);
        (m & 1 == 1, t[0])
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_and_scalar_agree() {
        use crate::node::Node8;
        use std::arch::x86_64::*;
        if !is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = Rng(11);
        for it in 0..20_000 {
            let mut node = Node8::UNUSED;
            let mut boxes = [Aabb::EMPTY; 8];
            let used = 1 + it % 8;
            for (i, b) in boxes.iter_mut().enumerate().take(used) {
                let (a, c) = (rng.v(), rng.v());
                *b = Aabb::new(a.min(c), a.max(c));
                if it % 3 == 0 && i == 0 {
                    b.max.x = b.min.x;
                }
                node.set_planes(i, &b.min.to_array(), &b.max.to_array(), 0);
            }
            let mut d = rng.v();
            if it % 4 == 0 {
                d.x = 0.0;
            }
            if it % 8 == 0 {
                d.y = -0.0;
            }
            if d.length() == 0.0 {
                d = Vec3::Z;
            }
            let mut o = rng.v() * 2.0;
            if it % 5 == 0 {
                o.x = boxes[0].min.x;
            }
            let ray = Ray::new(o, d);
            let s = RayScalar::new(&ray);
            // SAFETY: AVX2 was detected above.
            let (mask, tn) = unsafe {
                let v = avx::RayAvx::new(&ray);
                let (m, t) = v.hit(&node, _mm256_set1_ps(0.0), 10.0);
                let mut tn = [0f32; 8];
                _mm256_storeu_ps(tn.as_mut_ptr(), t);
                (m, tn)
            };
            for i in 0..8 {
                let (h, t) = if i < used {
                    scalar_box(&s, &boxes[i], 0.0, 10.0)
                } else {
                    (false, 0.0)
                };
                assert_eq!(mask >> i & 1 == 1, h, "ray {ray:?} child {i}");
                if h {
                    assert_eq!(t, tn[i]);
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
        assert_eq!(RayPre::new(&ray).hit(&node, 0.0, f32::INFINITY).0, 1);
        assert_eq!(RayScalar::new(&ray).hit(&node, 0.0, f32::INFINITY).0, 1);
    }
}
