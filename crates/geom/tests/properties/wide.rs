//! The wide kernels (`intersect_links4`, `occludes_links4`, and the portable build of the same
//! kernel) against the scalar
//! `intersect_link` run over the same lanes in order with a shrinking `t_max`, the loop they
//! replace. They are written to perform the scalar kernel's operations in the same order, so the
//! check is exact: same lane, same surface, same bits of `t`.
//!
//! Groups mix every kind `random_link` makes (proper cones, cylinders, pointed ends, one sphere
//! inside the other, both radii 0) with roots (no parent) and padded lanes, and rays from
//! outside, from inside a lane's solid, along a lane's axis, and 10⁵ units from the origin.

use crate::common::*;
use gtubes_geom::{
    intersect_link, intersect_links4, intersect_links4_portable, occludes_link, occludes_links4,
    LinkHit, Surface,
};
use gtubes_math::{Sphere, Vec3};

/// What the scalar leaf loop finds: (lane, t, surface) of the nearest hit, first lane on ties.
fn scalar<const N: usize>(
    (org, dir): (Vec3, Vec3),
    a: &[Sphere; N],
    b: &[Sphere; N],
    has_b: u32,
    valid: u32,
    t_min: f32,
    t_max: f32,
) -> (Option<(usize, u32, Surface)>, bool) {
    let (mut best, mut t_far, mut occluded) = (None, t_max, false);
    for i in (0..N).filter(|i| valid >> i & 1 != 0) {
        let bi = (has_b >> i & 1 != 0).then_some(b[i]);
        if let Some(h) = intersect_link(org, dir, a[i], bi, t_min, t_far) {
            t_far = h.t;
            best = Some((i, h.t.to_bits(), h.surface));
        }
        occluded |= occludes_link(org, dir, a[i], bi, t_min, t_max);
    }
    (best, occluded)
}

fn key(h: Option<(usize, LinkHit)>) -> Option<(usize, u32, Surface)> {
    h.map(|(i, h)| (i, h.t.to_bits(), h.surface))
}

/// A group of `N` random links, shifted by `shift`, with random parents and padding; last, the
/// links as generated, for aiming rays.
type Group<const N: usize> = ([Sphere; N], [Sphere; N], u32, u32, [(Sphere, Sphere); N]);
fn group<const N: usize>(rng: &mut Rng, shift: Vec3) -> Group<N> {
    let (mut a, mut b) = ([Sphere::default(); N], [Sphere::default(); N]);
    let mut aim = [(Sphere::default(), Sphere::default()); N];
    let (mut has_b, mut valid) = (0, 0);
    for i in 0..N {
        let (sa, sb, _) = random_link(rng);
        // Spread the lanes so rays meet some and miss others.
        let off = shift + rng.in_box(3.0);
        a[i] = Sphere::new(sa.center + off, sa.radius);
        b[i] = Sphere::new(sb.center + off, sb.radius);
        aim[i] = (a[i], b[i]);
        if rng.f() < 0.85 {
            has_b |= 1 << i;
        } else if rng.f() < 0.5 {
            b[i] = Sphere::new(Vec3::splat(f32::NAN), -1.0); // unused parent: any value
        }
        if rng.f() < 0.9 {
            valid |= 1 << i;
        } else if rng.f() < 0.5 {
            a[i] = Sphere::default(); // padding, as the scene leaves it
        }
    }
    (a, b, has_b, valid, aim)
}

/// A ray for the group: from outside towards a lane, from inside a lane, or along an axis.
fn ray<const N: usize>(rng: &mut Rng, aim: &[(Sphere, Sphere); N]) -> (Vec3, Vec3) {
    let i = (rng.next_u64() % N as u64) as usize;
    let (a, b) = aim[i];
    let x = rng.f();
    if x < 0.6 {
        random_ray(rng, a, b)
    } else if x < 0.85 {
        // From inside: a point between the centres, near the axis.
        let p = a.center + rng.f() * (b.center - a.center);
        (p + 0.1 * a.radius.max(b.radius) * rng.unit(), rng.unit())
    } else {
        let d = b.center - a.center;
        let d = d.try_normalize().unwrap_or(Vec3::X);
        (a.center - 3.0 * d + 0.2 * a.radius * rng.unit(), d)
    }
}

fn check(seed: u64, shift: Vec3, groups: usize) -> (usize, usize) {
    let mut rng = Rng::new(seed);
    let (mut hits, mut cones) = (0, 0);
    for _ in 0..groups {
        let (a, b, has_b, valid, aim) = group::<4>(&mut rng, shift);
        for _ in 0..8 {
            let r = ray(&mut rng, &aim);
            let (t_min, t_max) = if rng.f() < 0.7 {
                (0.0, f32::INFINITY)
            } else {
                (rng.range(-1.0, 2.0), rng.range(2.0, 12.0))
            };
            let (want, occ) = scalar(r, &a, &b, has_b, valid, t_min, t_max);
            let (o, d) = r;
            let p = intersect_links4_portable(o, d, &a, &b, has_b, valid, t_min, t_max);
            assert_eq!(key(p), want, "portable, seed {seed}");
            let got = intersect_links4(o, d, &a, &b, has_b, valid, t_min, t_max);
            let got_occ = occludes_links4(o, d, &a, &b, has_b, valid, t_min, t_max);
            assert_eq!(
                key(got),
                want,
                "seed {seed}, ray {r:?}, t {t_min}..{t_max}, a {a:?}, b {b:?}, {has_b:b} {valid:b}"
            );
            assert_eq!(got_occ, occ, "occlusion, seed {seed}, ray {r:?}");
            hits += want.is_some() as usize;
            cones += matches!(want, Some((_, _, Surface::Cone))) as usize;
        }
    }
    (hits, cones)
}

#[test]
fn four_lanes_match_scalar_bit_for_bit() {
    let (hits, cones) = check(4, Vec3::ZERO, 30_000);
    // Coverage: the comparison is only worth something if most groups are hit, on both surfaces.
    assert!(
        hits > 120_000 && cones > 45_000,
        "{hits} hits, {cones} cone hits"
    );
}

#[test]
fn far_from_origin_match_scalar() {
    let far = Vec3::new(70_000.0, -90_000.0, 110_000.0);
    let (hits, cones) = check(41, far, 10_000);
    assert!(
        hits > 25_000 && cones > 10_000,
        "{hits} hits, {cones} cone hits"
    );
}

#[test]
fn degenerate_lanes() {
    // Both radii 0, one sphere inside the other, a root, and a zero-length link, in one group.
    let a = [
        Sphere::new(Vec3::ZERO, 0.0),
        Sphere::new(Vec3::ZERO, 2.0),
        Sphere::new(Vec3::new(0.0, 3.0, 0.0), 1.0),
        Sphere::new(Vec3::new(0.0, -3.0, 0.0), 0.5),
    ];
    let b = [
        Sphere::new(Vec3::X, 0.0),
        Sphere::new(Vec3::new(0.5, 0.0, 0.0), 1.0),
        Sphere::default(),
        a[3],
    ];
    let has_b = 0b1011;
    for (org, dir) in [
        (Vec3::new(0.5, 0.0, -5.0), Vec3::Z),
        (Vec3::new(0.0, 3.0, -5.0), Vec3::Z),
        (Vec3::new(0.0, -3.0, -5.0), Vec3::Z),
        (Vec3::new(-5.0, 0.0, 0.0), Vec3::X),
        (Vec3::ZERO, Vec3::Y),
    ] {
        let (want, occ) = scalar((org, dir), &a, &b, has_b, 0b1111, 0.0, f32::INFINITY);
        let got = intersect_links4(org, dir, &a, &b, has_b, 0b1111, 0.0, f32::INFINITY);
        assert_eq!(key(got), want, "{org} {dir}");
        assert_eq!(
            occludes_links4(org, dir, &a, &b, has_b, 0b1111, 0.0, f32::INFINITY),
            occ
        );
    }
}
