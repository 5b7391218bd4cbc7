//! The combined-link leaf test (`link.rs`) for 4 links at once: one link per SSE lane. The
//! kernel is generic over the lane type ([`crate::simd::Lanes`]: SSE on x86-64, a portable
//! 4-lane array elsewhere); an 8-lane AVX build was measured and removed (below), so leaves of
//! 5-8 links run two 4-lane groups.
//!
//! # Lane layout
//!
//! The scene stores spheres as AoS, 16 bytes each (centre x, y, z, radius). A group of links is
//! given as two arrays, `a[i]` (the link's own sphere) and `b[i]` (its predecessor), plus two bit
//! masks: `has_b` (lane `i` has a stump, i.e. a parent) and `valid` (lane `i` is a link at all;
//! a leaf of 5 links is a full group and one with `valid = 0b0001`). Each array is loaded with
//! one unaligned 16-byte load per sphere and transposed in registers (`_MM_TRANSPOSE4_PS`),
//! giving the lane vectors `ax ay az ar | bx by bz br`. The ray is splatted. From there every line of the kernel is the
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

/// Solid intervals of 4 links (sphere `a[i]` and, where bit `i` of `has_b` is set, the stump
/// from `a[i]` to `b[i]`): what [`crate::sphere_interval`] and
/// `TangentCone::new(a, b).and_then(|c| c.interval(org, dir))` give lane by lane, bit for bit.
/// Lanes without an interval have their bit clear in `sphere_ok` / `stump_ok` and garbage in
/// the arrays.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkIntervals4 {
    /// Sphere entry per lane.
    pub sphere_in: [f32; 4],
    /// Sphere exit per lane.
    pub sphere_out: [f32; 4],
    /// Lanes with a sphere interval.
    pub sphere_ok: u32,
    /// Stump entry per lane.
    pub stump_in: [f32; 4],
    /// Stump exit per lane.
    pub stump_out: [f32; 4],
    /// Lanes with a stump interval.
    pub stump_ok: u32,
}

/// The interval kernel, lane-generic. Line by line the scalar code of `sphere_roots`,
/// `TangentCone::new`, `TangentCone::interval` and `solve_quadratic`, every branch computed
/// for all lanes and chosen by a select, so each lane rounds exactly as the scalar code does.
#[inline(always)]
fn intervals_lanes<W: Lanes>(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere],
    b: &[Sphere],
    has_b: u32,
    valid: u32,
) -> LinkIntervals4 {
    let [ax, ay, az, ar] = W::spheres(a);
    let [bx, by, bz, br] = W::spheres(b);
    let zero = W::splat(0.0);
    let dv = [W::splat(dir.x), W::splat(dir.y), W::splat(dir.z)];
    let valid = W::from_bits(valid);
    let mut out = LinkIntervals4::default();

    // `sphere_roots`.
    let rel = [
        W::splat(org.x) - ax,
        W::splat(org.y) - ay,
        W::splat(org.z) - az,
    ];
    let s_shift = -dot(rel, dv);
    let q = madd(rel, s_shift, dv);
    let s_disc = ar * ar - dot(q, q);
    let s_ok = valid & s_disc.gt(zero);
    out.sphere_ok = W::bits(s_ok);
    if out.sphere_ok != 0 {
        let h = s_disc.sqrt();
        (s_shift - h).store(&mut out.sphere_in);
        (s_shift + h).store(&mut out.sphere_out);
    }

    // `TangentCone::new`: the cone exists for g > 0.
    let d = [bx - ax, by - ay, bz - az];
    let len2 = dot(d, d);
    let dr = br - ar;
    let g = len2 - dr * dr;
    let mut ok = W::from_bits(has_b) & valid & g.gt(zero);
    if W::bits(ok) == 0 {
        return out;
    }
    let length = len2.sqrt();
    let sqrt_g = g.sqrt();
    let cos_half_angle = sqrt_g / length;
    let axis = [d[0] / length, d[1] / length, d[2] / length];
    let slope = dr / sqrt_g;
    let radius0 = ar / cos_half_angle;
    let s0 = -ar * dr / length;
    let s1 = length - br * dr / length;

    // `TangentCone::interval`: re-centre at the stump's centre (`rel` is `org - p0` already).
    let mid = W::splat(0.5) * (s0 + s1);
    let t_shift = dot(
        [
            axis[0] * mid - rel[0],
            axis[1] * mid - rel[1],
            axis[2] * mid - rel[2],
        ],
        dv,
    );
    let o = madd(rel, t_shift, dv);
    let (oe, de) = (dot(o, axis), dot(dv, axis));

    // Slab; `de = 0` takes all of the line or none of it.
    let inv = W::splat(1.0) / de;
    let (t0, t1) = ((s0 - oe) * inv, (s1 - oe) * inv);
    let de_zero = de.eq(zero);
    let inf = W::splat(f32::INFINITY);
    let ta = W::select(de_zero, -inf, t0.min(t1));
    let tb = W::select(de_zero, inf, t0.max(t1));
    ok = ok & !(de_zero & !(oe.ge(s0) & oe.le(s1)));

    // Cone solid F(t) = A t² + 2 B t + C <= 0.
    let (u, w) = (cross(axis, o), cross(axis, dv));
    let h0 = radius0 + slope * oe;
    let h1 = slope * de;
    let qa = dot(w, w) - h1 * h1;
    let qb = dot(u, w) - h0 * h1;
    let qc = dot(u, u) - h0 * h0;

    // `solve_quadratic`, and which of its outcomes each lane has.
    let disc = qb * qb - qa * qc;
    let a_zero = qa.eq(zero);
    let no_roots = disc.lt(zero) | (a_zero & qb.eq(zero));
    let q = -(qb + disc.sqrt().copysign(qb));
    let (r0, r1) = (q / qa, qc / q);
    let ordered = r0.le(r1);
    let q0 = q.eq(zero);
    let mut lo_root = W::select(q0, zero, W::select(ordered, r0, r1));
    let mut hi_root = W::select(q0, zero, W::select(ordered, r1, r0));
    if W::bits(ok & a_zero & !no_roots) != 0 {
        // The linear root -C / 2B, for rays parallel to a generating line.
        let t = -qc / (W::splat(2.0) * qb);
        lo_root = W::select(a_zero, t, lo_root);
        hi_root = W::select(a_zero, t, hi_root);
    }

    // The `match` of `interval`, arm by arm; `A < 0` is "neither A > 0 nor A = 0", as there.
    let a_pos = qa.gt(zero);
    // No sign change: inside everywhere, or nowhere.
    let inside_all = qa.lt(zero) | (a_zero & qc.le(zero));
    ok = ok & !(no_roots & !inside_all);
    // A > 0.
    let pos = (ta.max(lo_root), tb.min(hi_root));
    // A = 0: a half line.
    let b_pos = qb.gt(zero);
    let lin = (
        W::select(b_pos, ta, ta.max(lo_root)),
        W::select(b_pos, tb.min(lo_root), tb),
    );
    // A < 0: the longer of the two pieces.
    let first = (ta, tb.min(lo_root));
    let second = (ta.max(hi_root), tb);
    let take_first = (first.1 - first.0).ge(second.1 - second.0);
    let neg = (
        W::select(take_first, first.0, second.0),
        W::select(take_first, first.1, second.1),
    );
    let pick = |p: W, l: W, n: W| W::select(a_pos, p, W::select(a_zero, l, n));
    let lo = W::select(no_roots, ta, pick(pos.0, lin.0, neg.0));
    let hi = W::select(no_roots, tb, pick(pos.1, lin.1, neg.1));
    out.stump_ok = W::bits(ok & lo.le(hi));
    if out.stump_ok != 0 {
        (t_shift + lo).store(&mut out.stump_in);
        (t_shift + hi).store(&mut out.stump_out);
    }
    out
}

/// Solid intervals of 4 links at once (see [`LinkIntervals4`]); lanes as for
/// [`intersect_links4`]: `a[i]` the link's sphere, `b[i]` its predecessor where bit `i` of
/// `has_b` is set, only lanes in `valid` count. `dir` must be unit.
#[inline]
pub fn link_intervals4(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
) -> LinkIntervals4 {
    #[cfg(target_arch = "x86_64")]
    type W = crate::simd::Sse4;
    #[cfg(not(target_arch = "x86_64"))]
    type W = Portable<4>;
    intervals_lanes::<W>(org, dir, a, b, has_b, valid)
}

/// [`link_intervals4`] on plain arrays: the tests' second reference. Not a hot path.
#[doc(hidden)]
pub fn link_intervals4_portable(
    org: Vec3,
    dir: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
) -> LinkIntervals4 {
    intervals_lanes::<Portable<4>>(org, dir, a, b, has_b, valid)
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

    use gtubes_testkit::Rng;

    /// The scalar pieces, as `Scene::pieces` computes them, bit patterns for exact comparison.
    fn scalar(org: Vec3, dir: Vec3, a: Sphere, b: Option<Sphere>) -> [Option<(u32, u32)>; 2] {
        let bits = |i: crate::Interval| (i.t_in.to_bits(), i.t_out.to_bits());
        [
            crate::sphere_interval(org, dir, a).map(bits),
            b.and_then(|b| crate::TangentCone::new(a, b))
                .and_then(|c| c.interval(org, dir))
                .map(bits),
        ]
    }

    fn lanes(r: &LinkIntervals4, i: usize) -> [Option<(u32, u32)>; 2] {
        [
            (r.sphere_ok >> i & 1 != 0)
                .then(|| (r.sphere_in[i].to_bits(), r.sphere_out[i].to_bits())),
            (r.stump_ok >> i & 1 != 0).then(|| (r.stump_in[i].to_bits(), r.stump_out[i].to_bits())),
        ]
    }

    /// A random link of one of the awkward kinds near `c`, of size about `s`.
    fn link(rng: &mut Rng, c: Vec3, s: f32) -> (Sphere, Sphere) {
        let p0 = c + rng.in_box(s);
        let r0 = rng.range(0.0, 0.5) * s;
        let kind = (rng.f() * 8.0) as u32;
        let (p1, r1) = match kind {
            // One sphere inside the other.
            0 => (p0 + rng.in_box(0.1 * s), r0 + 0.3 * s),
            // Zero length.
            1 => (p0, rng.range(0.0, 0.5) * s),
            // Zero radius at one or both ends.
            2 => (p0 + rng.in_box(s), 0.0),
            3 => (p0 + rng.in_box(s), if rng.f() < 0.5 { 0.0 } else { r0 }),
            // Cylinders.
            4 | 5 => (p0 + rng.in_box(2.0 * s), r0),
            // Long thin links.
            6 => (p0 + rng.in_box(20.0 * s), 0.01 * s),
            _ => (p0 + rng.in_box(s), rng.range(0.0, 0.5) * s),
        };
        let (r0, r1) = if kind == 3 && rng.f() < 0.5 {
            (0.0, r1)
        } else {
            (r0, r1)
        };
        (Sphere::new(p0, r0), Sphere::new(p1, r1))
    }

    #[test]
    fn intervals_match_scalar_bit_for_bit() {
        let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
        let (mut stumps, mut spheres) = (0, 0);
        for round in 0..40_000 {
            // Scene near the origin, or far from it with the camera near or at the origin.
            let (c, s) = match round % 4 {
                0 => (Vec3::ZERO, 1.0),
                1 => (Vec3::new(1.0e5, -3.0e4, 2.0e5), 1.0),
                2 => (rng.in_box(100.0), 1.0e-3),
                _ => (rng.in_box(10.0), 5.0),
            };
            let mut a = [Sphere::default(); 4];
            let mut b = [Sphere::default(); 4];
            for i in 0..4 {
                (a[i], b[i]) = link(&mut rng, c, s);
            }
            let has_b = (rng.f() * 16.0) as u32;
            let valid = if round % 7 == 0 { 0b0111 } else { 0b1111 };
            let org = if round % 8 == 1 {
                Vec3::ZERO
            } else {
                c + rng.in_box(5.0 * s)
            };
            // Aimed at a link point, or along a link's axis, or anywhere.
            let k = (rng.f() * 4.0) as usize;
            let dir = match round % 3 {
                0 => ((a[k].center + rng.f() * (b[k].center - a[k].center)) - org)
                    .try_normalize()
                    .unwrap_or(Vec3::X),
                1 => (b[k].center - a[k].center)
                    .try_normalize()
                    .map(|e| if rng.f() < 0.5 { e } else { -e })
                    .unwrap_or(Vec3::Y),
                _ => rng.unit(),
            };
            // Parallel to the axis and through it, for the axis-aligned case too.
            let (org, dir) = if round % 11 == 0 {
                let e = Vec3::Z;
                b[k].center = a[k].center + rng.range(0.0, 2.0) * s * e;
                (a[k].center - 3.0 * s * e, e)
            } else {
                (org, dir)
            };
            let got = link_intervals4(org, dir, &a, &b, has_b, valid);
            let port = link_intervals4_portable(org, dir, &a, &b, has_b, valid);
            for i in 0..4 {
                let want = if valid >> i & 1 != 0 {
                    scalar(org, dir, a[i], (has_b >> i & 1 != 0).then_some(b[i]))
                } else {
                    [None, None]
                };
                spheres += want[0].is_some() as u32;
                stumps += want[1].is_some() as u32;
                let ctx = || format!("round {round} lane {i}: {org} {dir} {:?} {:?}", a[i], b[i]);
                assert_eq!(lanes(&got, i), want, "{}", ctx());
                assert_eq!(lanes(&port, i), want, "{}", ctx());
            }
        }
        // The rays do hit things, of both kinds.
        assert!(spheres > 5_000 && stumps > 5_000, "{spheres} {stumps}");
    }
}
