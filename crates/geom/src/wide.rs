//! The combined-link leaf test (`link.rs`) for 4 or 8 links at once: one link per SIMD lane.
//!
//! # Lane layout
//!
//! The scene stores spheres as AoS, 16 bytes each (centre x, y, z, radius). A group of links is
//! given as two arrays, `a[i]` (the link's own sphere) and `b[i]` (its predecessor), plus two bit
//! masks: `has_b` (lane `i` has a stump, i.e. a parent) and `valid` (lane `i` is a link at all;
//! a leaf of 5 links is a full group and one with `valid = 0b0001`). Each array is loaded with
//! one unaligned 16-byte load per sphere and transposed in registers (`_MM_TRANSPOSE4_PS`;
//! for 8 lanes the same transpose inside both 128-bit halves), giving lanes
//! `ax ay az ar | bx by bz br`. The ray is splatted. From there every line of the kernel is the
//! scalar kernel's line (`sphere_roots`, `lateral_hit`, `solve_quadratic`) with the same
//! operations in the same order, branches replaced by per-lane selects, so each lane computes
//! exactly the scalar result, recentring and all: the far-from-origin precision is kept.
//!
//! # Closest hit across lanes
//!
//! The scalar leaf loop shrinks `t_max` after each hit; here all lanes share the caller's `t_max`
//! and the winner is the smallest `t`, lowest lane on ties. That is the same answer: in each
//! lane the candidates (sphere `t0`, `t1`; cone roots) are tried in increasing `t`, so a smaller
//! bound either keeps the lane's answer or rejects it outright, and a later slot with an equal
//! `t` never replaces an earlier one in the scalar loop either. Within a lane, the cone wins
//! only when strictly nearer than the sphere hit, as in `intersect_link`.
//!
//! # Early outs
//!
//! Both discriminants (sphere `r² - |q|²`, cone `B² - A C`) are formed before any square root:
//! when no lane has a real root the group returns after one division (`1 / L²`, which the
//! cone coefficients need; see `cone.rs` for why it is not multiplied out). The linear-root case
//! (`A = 0`, a ray parallel to a generating line) costs its extra division only when some lane
//! has it. The occlusion test returns on any sphere hit before solving the cone.
//!
//! # Measured and tried
//!
//! `gtubes bench --size 1024x1024 --frames 5 --threads 2` on the 2 shared cores, CPU seconds per
//! frame, medians of 5 alternating runs, same build (BVH of commit faf02c9) with the scene's
//! leaf loop switched between the scalar kernel and this one:
//!
//! | scene          | scalar loop          | 4-lane SSE           |
//! |----------------|----------------------|----------------------|
//! | `streamvar_1m` | 0.480 s (4.37 Mray/s) | 0.407 s (5.15 Mray/s) |
//! | `neuron_1m`    | 0.275 s (7.61 Mray/s) | 0.268 s (7.84 Mray/s) |
//!
//! (`neuron_1m` tests 1.3 links per primary ray, `streamvar_1m` ~10: the gain follows.)
//! Running the wide test twice per leaf puts its cost, gather included, at ~0.065 s of the
//! 0.407 s; the scalar loop cost ~0.135 s. The rest is traversal.
//!
//! Tried: an 8-lane AVX build of the same kernel (the lane trait implemented for `__m256`,
//! compiled inside a `#[target_feature(enable = "avx")]` function behind
//! `is_x86_feature_detected!`) for leaves of 5-8 links: 0.415 vs 0.418 s and 0.429 vs 0.427 s
//! against two SSE passes, i.e. no gain (half-filled 8-lane groups, and 256-bit divides and
//! square roots are no cheaper per lane), so it was removed. FMA was not tried: it changes the
//! rounding, and bit-identical results with the scalar oracle are worth more. Also: writing
//! the component arithmetic with `[0, 1, 2].map(..)` left `array::map` calls in the optimised
//! code; the helpers below spell components out.

use crate::link::{LinkHit, Surface};
use crate::simd::{Lanes, Portable};
use gtubes_math::{Sphere, Vec3};

/// Per-lane outcome of the link test: hit distances and which surface.
struct Lanesult<W: Lanes> {
    /// Hit distance, `+inf` in lanes without a hit.
    t: W,
    /// Lanes with a hit.
    hit: u32,
    /// Lanes whose hit is on the stump (the rest are on sphere `a`).
    cone: u32,
}

/// Everything up to the discriminants, shared by the closest and the occlusion test.
struct Setup<W: Lanes> {
    /// Sphere: recentring shift, discriminant `r² - |q|²`, lanes with a real root.
    s_shift: W,
    s_disc: W,
    s_ok: W::Mask,
    /// Cone: recentring shift, quadratic `A t² + 2 B t + C`, its discriminant, the axial
    /// coordinate `y = y0 + r y1` and its slab `[y_lo, y_hi]`, lanes with a real root.
    c_shift: W,
    qa: W,
    qb: W,
    qc: W,
    c_disc: W,
    y0: W,
    y1: W,
    y_lo: W,
    y_hi: W,
    c_ok: W::Mask,
}

#[inline(always)]
fn dot<W: Lanes>(a: [W; 3], b: [W; 3]) -> W {
    // glam's order: (x x' + y y') + z z'.
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross<W: Lanes>(a: [W; 3], b: [W; 3]) -> [W; 3] {
    // glam's order of operations, for bit-identical results.
    [
        a[1] * b[2] - b[1] * a[2],
        a[2] * b[0] - b[2] * a[0],
        a[0] * b[1] - b[0] * a[1],
    ]
}

/// `p + s v`, per component (two roundings, no FMA, as the scalar code).
#[inline(always)]
fn madd<W: Lanes>(p: [W; 3], s: W, v: [W; 3]) -> [W; 3] {
    // Written out: `array::map` with a closure was left as a call in the AVX build.
    [p[0] + s * v[0], p[1] + s * v[1], p[2] + s * v[2]]
}

#[inline(always)]
fn setup<W: Lanes>(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere],
    b: &[Sphere],
    has_b: u32,
    valid: u32,
) -> Setup<W> {
    debug_assert!(a.len() >= W::N && b.len() >= W::N);
    let [ax, ay, az, ar] = W::spheres(a);
    let [bx, by, bz, br] = W::spheres(b);
    let zero = W::splat(0.0);
    let half = W::splat(0.5);
    let dv = [W::splat(dir.x), W::splat(dir.y), W::splat(dir.z)];
    let valid = W::from_bits(valid);

    // Sphere a (`sphere_roots`): shift to the ray point closest to the centre.
    let rel = [
        W::splat(org.x) - ax,
        W::splat(org.y) - ay,
        W::splat(org.z) - az,
    ];
    let s_shift = -dot(rel, dv);
    let q = madd(rel, s_shift, dv);
    let s_disc = ar * ar - dot(q, q);
    let s_ok = valid & s_disc.gt(zero);

    // Stump towards b (`lateral_hit`), re-centred at the link midpoint.
    let d = [bx - ax, by - ay, bz - az];
    let len2 = dot(d, d);
    let dr = br - ar;
    let g = len2 - dr * dr;
    let exists = W::from_bits(has_b) & valid & g.gt(zero) & (ar.gt(zero) | br.gt(zero));
    let inv_len2 = W::splat(1.0) / len2;
    let relc = [
        rel[0] - half * d[0],
        rel[1] - half * d[1],
        rel[2] - half * d[2],
    ];
    let c_shift = -dot(relc, dv);
    let o = madd(relc, c_shift, dv);
    let y0 = dot(d, o) + half * len2;
    let y1 = dot(d, dv);
    let kappa = dr * inv_len2;
    let h0 = ar + kappa * y0;
    let h1 = kappa * y1;
    let (u, w) = (cross(d, o), cross(d, dv));
    let f = g * inv_len2 * inv_len2;
    let qa = f * dot(w, w) - h1 * h1;
    let qb = f * dot(u, w) - h0 * h1;
    let qc = f * dot(u, u) - h0 * h0;
    let c_disc = qb * qb - qa * qc;
    // `solve_quadratic` rejects only `disc < 0` (NaN goes on and fails later compares).
    let c_ok = exists & !c_disc.lt(zero);
    Setup {
        s_shift,
        s_disc,
        s_ok,
        c_shift,
        qa,
        qb,
        qc,
        c_disc,
        y0,
        y1,
        y_lo: -ar * dr,
        y_hi: len2 - br * dr,
        c_ok,
    }
}

/// The two cone roots `r_lo <= r_hi` of `solve_quadratic`, lane by lane, and the lanes that
/// still have roots (the linear case with `B = 0` has none).
#[inline(always)]
fn cone_roots<W: Lanes>(s: &Setup<W>) -> (W, W, W::Mask) {
    let zero = W::splat(0.0);
    let q = -(s.qb + s.c_disc.sqrt().copysign(s.qb));
    let (r0, r1) = (q / s.qa, s.qc / q);
    let ordered = r0.le(r1);
    let (mut lo, mut hi) = (W::select(ordered, r0, r1), W::select(ordered, r1, r0));
    // q = 0 (B = 0 and a zero discriminant): the double root 0.
    let q0 = q.eq(zero);
    lo = W::select(q0, zero, lo);
    hi = W::select(q0, zero, hi);
    let mut ok = s.c_ok;
    let linear = s.qa.eq(zero);
    if W::bits(linear & ok) != 0 {
        // A = 0: the single root -C / 2B, none when B = 0 too.
        let t = -s.qc / (W::splat(2.0) * s.qb);
        lo = W::select(linear, t, lo);
        hi = W::select(linear, t, hi);
        ok = ok & !(linear & s.qb.eq(zero));
    }
    (lo, hi, ok)
}

/// A cone root's distance and whether it is in `(t_min, t_far)` and on the stump.
#[inline(always)]
fn cone_candidate<W: Lanes>(s: &Setup<W>, r: W, t_min: W, t_far: W) -> (W, W::Mask) {
    let t = s.c_shift + r;
    let y = s.y0 + r * s.y1;
    (t, t.gt(t_min) & t.lt(t_far) & y.ge(s.y_lo) & y.le(s.y_hi))
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn closest_lanes<W: Lanes>(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere],
    b: &[Sphere],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> Option<Lanesult<W>> {
    let s = setup::<W>(org, dir, a, b, has_b, valid);
    if W::bits(s.s_ok | s.c_ok) == 0 {
        return None;
    }
    let (tmin, tmax, inf) = (W::splat(t_min), W::splat(t_max), W::splat(f32::INFINITY));

    // Sphere: the entry, or the exit for an origin inside (`sphere_hit`).
    let h = s.s_disc.sqrt();
    let (t0, t1) = (s.s_shift - h, s.s_shift + h);
    let in0 = t0.gt(tmin) & t0.lt(tmax);
    let in1 = t1.gt(tmin) & t1.lt(tmax);
    let s_hit = s.s_ok & (in0 | in1);
    let t_s = W::select(in0, t0, t1);
    // The stump must beat the sphere hit (`intersect_link`'s `t_far`).
    let t_far = W::select(s_hit, t_s, tmax);

    let (lo, hi, c_ok) = cone_roots(&s);
    let (tc0, ok0) = cone_candidate(&s, lo, tmin, t_far);
    let (tc1, ok1) = cone_candidate(&s, hi, tmin, t_far);
    let c_hit = c_ok & (ok0 | ok1);
    let t_c = W::select(ok0, tc0, tc1);

    let t = W::select(c_hit, t_c, W::select(s_hit, t_s, inf));
    let hit = W::bits(c_hit | s_hit);
    (hit != 0).then(|| Lanesult {
        t,
        hit,
        cone: W::bits(c_hit),
    })
}

#[inline(always)]
fn nearest<W: Lanes>(r: Lanesult<W>) -> (usize, LinkHit) {
    let t = r.t.reduce_min();
    let lane = (W::bits(r.t.eq(W::splat(t))) & r.hit).trailing_zeros() as usize;
    let surface = if r.cone >> lane & 1 != 0 {
        Surface::Cone
    } else {
        Surface::Sphere
    };
    (lane, LinkHit { t, surface })
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn occludes_lanes<W: Lanes>(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere],
    b: &[Sphere],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> bool {
    let s = setup::<W>(org, dir, a, b, has_b, valid);
    if W::bits(s.s_ok | s.c_ok) == 0 {
        return false;
    }
    let (tmin, tmax) = (W::splat(t_min), W::splat(t_max));
    let h = s.s_disc.sqrt();
    let (t0, t1) = (s.s_shift - h, s.s_shift + h);
    let in0 = t0.gt(tmin) & t0.lt(tmax);
    let in1 = t1.gt(tmin) & t1.lt(tmax);
    if W::bits(s.s_ok & (in0 | in1)) != 0 {
        return true;
    }
    let (lo, hi, c_ok) = cone_roots(&s);
    let (_, ok0) = cone_candidate(&s, lo, tmin, tmax);
    let (_, ok1) = cone_candidate(&s, hi, tmin, tmax);
    W::bits(c_ok & (ok0 | ok1)) != 0
}

/// [`crate::intersect_link`] for 4 links at once: the nearest hit with `t_min < t < t_max`
/// over the lanes set in `valid`, as (lane, hit); ties go to the lowest lane, so the result is
/// what the scalar kernel gives called on lanes 0..3 in order with a shrinking `t_max`.
/// Lane `i` is sphere `a[i]` plus, when bit `i` of `has_b` is set, the stump towards `b[i]`
/// (`b[i]` is ignored otherwise; any value will do). Lanes not in `valid` are never hit, so a
/// short group can be padded with anything, e.g. `Sphere::default()`. `dir` must be unit.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn intersect_links4(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> Option<(usize, LinkHit)> {
    #[cfg(target_arch = "x86_64")]
    type W = crate::simd::Sse4;
    #[cfg(not(target_arch = "x86_64"))]
    type W = Portable<4>;
    closest_lanes::<W>(org, dir, a, b, has_b, valid, t_min, t_max).map(nearest)
}

/// [`crate::occludes_link`] for 4 links at once: true when any lane in `valid` has a surface
/// hit with `t_min < t < t_max`. Arguments as for [`intersect_links4`].
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn occludes_links4(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    type W = crate::simd::Sse4;
    #[cfg(not(target_arch = "x86_64"))]
    type W = Portable<4>;
    occludes_lanes::<W>(org, dir, a, b, has_b, valid, t_min, t_max)
}

/// The same kernel on plain arrays, whatever the target: the reference the tests hold the SIMD
/// versions to. Not a hot path.
#[doc(hidden)]
#[allow(clippy::too_many_arguments)]
pub fn intersect_links4_portable(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> Option<(usize, LinkHit)> {
    closest_lanes::<Portable<4>>(org, dir, a, b, has_b, valid, t_min, t_max).map(nearest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intersect_link;

    const INF: f32 = f32::INFINITY;

    #[test]
    fn lanes_match_scalar_on_a_tube() {
        let a = [
            Sphere::new(Vec3::ZERO, 1.0),
            Sphere::new(Vec3::new(10.0, 0.0, 0.0), 1.0),
            Sphere::new(Vec3::new(20.0, 0.0, 0.0), 0.5),
            Sphere::default(),
        ];
        let b = [Sphere::default(), a[0], a[1], Sphere::default()];
        let (has_b, valid) = (0b0110, 0b0111);
        for (org, dir) in [
            (Vec3::new(5.0, 0.0, -5.0), Vec3::Z),
            (Vec3::new(-5.0, 0.0, 0.0), Vec3::X),
            (Vec3::new(25.0, 0.0, 0.0), -Vec3::X),
            (Vec3::new(15.0, 0.2, 0.0), Vec3::Y),
            (Vec3::new(5.0, 3.0, 0.0), Vec3::Z),
        ] {
            let mut want = None;
            let mut t_far = INF;
            for i in 0..4 {
                if valid >> i & 1 == 0 {
                    continue;
                }
                let bi = (has_b >> i & 1 != 0).then_some(b[i]);
                if let Some(h) = intersect_link(org, dir, a[i], bi, 0.0, t_far) {
                    t_far = h.t;
                    want = Some((i, h.t, h.surface));
                }
            }
            let got = intersect_links4(org, dir, &a, &b, has_b, valid, 0.0, INF)
                .map(|(i, h)| (i, h.t, h.surface));
            assert_eq!(got, want, "{org} {dir}");
            let p = intersect_links4_portable(org, dir, &a, &b, has_b, valid, 0.0, INF)
                .map(|(i, h)| (i, h.t, h.surface));
            assert_eq!(p, want);
            assert_eq!(
                occludes_links4(org, dir, &a, &b, has_b, valid, 0.0, INF),
                want.is_some()
            );
        }
    }

    #[test]
    fn invalid_lanes_never_hit() {
        let a = [Sphere::new(Vec3::ZERO, 1.0); 4];
        let org = Vec3::new(0.0, 0.0, -5.0);
        assert!(intersect_links4(org, Vec3::Z, &a, &a, 0, 0, 0.0, INF).is_none());
        assert!(!occludes_links4(org, Vec3::Z, &a, &a, 0b1111, 0, 0.0, INF));
        let (lane, h) = intersect_links4(org, Vec3::Z, &a, &a, 0, 0b1100, 0.0, INF).unwrap();
        assert_eq!((lane, h.t, h.surface), (2, 4.0, Surface::Sphere));
    }
}
