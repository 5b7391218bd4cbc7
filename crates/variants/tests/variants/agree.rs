//! Every variant renders the shipped scene's depth buffer, through the shipped renderers.
//!
//! All variants intersect the same surface (the union of spheres and tangent stumps), so depths
//! agree to rounding. The on-the-fly variants run the shipped kernels' arithmetic (scalar link
//! kernel, `intersect_stump`, the sphere kernel), which the shipped 4-lane kernel reproduces bit
//! for bit, so they must agree exactly, with no flips at all. The precomputed variants solve the
//! cone quadric in another (unit-axis) form from rounded records, so a pixel can flip between
//! hit and miss where its ray passes within rounding of a silhouette: the discriminant
//! `B² - AC` carries an error of ~ε B² with B ~ A L after re-centring, which moves the silhouette
//! by ~ε (L/r)² r, about 2e-5 r for the demo neuron's links (L/r up to ~12). Against ~3,000
//! silhouette pixels of size ~r per view that is ~0.1 expected flips per image; we allow 2 per
//! view and require every flipped pixel to have a neighbour of the other kind in the shipped image (a
//! silhouette).
//! Observed: 1 flip in the 12 precomputed images (demo neuron, view from +z). Near a grazing
//! root the depth error grows like sqrt(ε)·r, so at most 2 pixels per view may exceed 1e-5
//! relative, and none 1e-3 (observed: none over 4e-6).

use gtubes_math::{Sphere, Vec3};
use gtubes_render::{render, Camera, RenderSettings};
use gtubes_scene::Scene;
use gtubes_tubes::TubeSet;
use gtubes_variants::{Tracer, Variant, VariantScene};

/// Degenerate links: a sphere inside its parent, zero-length links with equal and unequal
/// radii, a pointed end, a zero-radius line, a sphere touching the inside of its parent, a lone
/// zero-radius point.
fn degenerate() -> TubeSet {
    let p = |x, y, z, r| Sphere::new(Vec3::new(x, y, z), r);
    let pts = vec![
        p(0.0, 0.0, 0.0, 2.0),  // 0 root
        p(0.3, 0.0, 0.0, 0.5),  // 1 inside 0
        p(0.3, 0.0, 0.0, 0.5),  // 2 zero length, equal radius
        p(0.3, 0.0, 0.0, 0.8),  // 3 zero length, bigger radius
        p(5.0, 0.0, 0.0, 0.5),  // 4 ordinary cone from 3 (partly inside 0)
        p(8.0, 1.0, 0.0, 0.0),  // 5 pointed end
        p(10.0, 1.0, 0.0, 0.0), // 6 zero-radius line: invisible
        p(12.0, 0.0, 0.0, 0.6), // 7 cone out of a point
        p(0.0, 4.0, 0.0, 0.7),  // 8 root of a cylinder
        p(6.0, 4.0, 1.0, 0.7),  // 9
        p(0.0, -4.0, 0.0, 1.0), // 10 root
        p(1.0, -4.0, 0.0, 2.0), // 11 holds 10, touching it inside (g = 0)
        p(9.0, -4.0, 0.0, 0.0), // 12 lone zero-radius point
        p(9.0, -3.0, 0.0, 0.9), // 13 lone sphere
    ];
    TubeSet::new(pts, &[-1, 0, 1, 2, 3, 4, 5, 6, -1, 8, -1, 10, -1, -1]).unwrap()
}

struct Diff {
    hits: usize,
    flips: usize,
    over_1e5: usize,
    max_rel: f32,
}

fn compare(want: &[f32], got: &[f32], w: usize) -> Diff {
    let mut d = Diff {
        hits: 0,
        flips: 0,
        over_1e5: 0,
        max_rel: 0.0,
    };
    let differs = |i: usize, hit: bool| want.get(i).is_some_and(|t| t.is_finite() != hit);
    for (i, (&a, &b)) in want.iter().zip(got).enumerate() {
        match (a.is_finite(), b.is_finite()) {
            (true, true) => {
                d.hits += 1;
                let rel = (a - b).abs() / a;
                if rel > 1e-5 {
                    d.over_1e5 += 1;
                }
                d.max_rel = d.max_rel.max(rel);
            }
            (false, false) => {}
            _ => {
                d.flips += 1;
                let (x, y) = (i % w, i / w);
                let near = [
                    (x > 0, i.wrapping_sub(1)),
                    (x + 1 < w, i + 1),
                    (y > 0, i.wrapping_sub(w)),
                    (true, i + w),
                ];
                assert!(
                    near.iter().any(|&(ok, j)| ok && differs(j, a.is_finite())),
                    "flip at ({x}, {y}) is not on a silhouette"
                );
            }
        }
    }
    d
}

fn check(name: &str, set: &TubeSet, size: u32, min_hits: usize) {
    let shipped = Scene::build(set);
    let views = [
        [0.0, 0.0, 1.0],
        [1.0, 0.3, 0.2],
        [0.2, 1.0, -0.5],
        [-0.4, -0.2, -1.0],
    ];
    for v in Variant::ALL {
        let scene = VariantScene::build(set, v).unwrap();
        assert_eq!(scene.variant(), v);
        for view in views {
            let cam = Camera::fit_view(Tracer::bounds(&shipped), view, size, size, 40.0);
            let want = render(&shipped, &cam, &RenderSettings::default());
            let got = scene.render(&cam, &RenderSettings::default());
            let d = compare(&want.depth, &got.depth, size as usize);
            let what = format!(
                "{name} {v} view {view:?}: {} hits, {} flips, {} over 1e-5, max rel {:e}",
                d.hits, d.flips, d.over_1e5, d.max_rel
            );
            eprintln!("{what}");
            assert!(d.hits >= min_hits, "{what}");
            match v {
                Variant::CombinedPrecomputed | Variant::SeparatePrecomputed => {
                    assert!(
                        d.flips <= 2 && d.over_1e5 <= 2 && d.max_rel <= 1e-3,
                        "{what}"
                    );
                }
                _ => assert!(d.flips == 0 && d.max_rel == 0.0, "{what}"),
            }
            // The renderer is the same, so the exact variants give the same normals and, where
            // the set has no colours (the default colour is the variants' colour), the same image,
            // except where two pieces are hit at exactly the same `t` (the depth above is then
            // equal): the shipped ray caster's packets meet the leaves in another order than the
            // variant's rays, so such a pixel may report the other piece's normal. At most 2
            // such pixels per view, their normals within 1e-2 (the same point on two surfaces
            // that meet there).
            if matches!(
                v,
                Variant::CombinedOnTheFly | Variant::CombinedOnTheFlyScalar
            ) {
                let ties: Vec<usize> = (0..want.normal.len() / 3)
                    .filter(|&p| want.normal[3 * p..3 * p + 3] != got.normal[3 * p..3 * p + 3])
                    .collect();
                let near = |p: usize| {
                    (0..3).all(|k| (want.normal[3 * p + k] - got.normal[3 * p + k]).abs() <= 1e-2)
                };
                assert!(
                    ties.len() <= 2 && ties.iter().all(|&p| near(p)),
                    "{what}: {ties:?}"
                );
                if set.colors().is_empty() {
                    let same = |p: usize| want.rgb[3 * p..3 * p + 3] == got.rgb[3 * p..3 * p + 3];
                    assert!(
                        (0..want.rgb.len() / 3).all(|p| same(p) || ties.contains(&p)),
                        "{what}"
                    );
                }
            }
        }
    }
}

#[test]
fn demo_neuron_agrees() {
    check("demo", &gtubes_gen::demo_neuron(1), 512, 2000);
}

#[test]
fn y_branch_agrees() {
    check("y", &gtubes_gen::y_branch(), 128, 1000);
}

#[test]
fn degenerate_links_agree() {
    check("degenerate", &degenerate(), 160, 1000);
}

#[test]
fn scene_closest_agrees_with_the_variants_ray_by_ray() {
    // Off-axis rays from inside the bounds too (the frames above all start outside).
    let set = gtubes_gen::y_branch();
    let shipped = Scene::build(&set);
    let scenes: Vec<_> = Variant::ALL
        .iter()
        .map(|&v| VariantScene::build(&set, v).unwrap())
        .collect();
    let mut rng = gtubes_testkit::Rng::new(12111);
    let mut next = || rng.signed();
    let mut hits = 0;
    for _ in 0..4000 {
        let org = Vec3::new(6.0 * next(), 5.0 + 8.0 * next(), 6.0 * next());
        let Some(dir) = Vec3::new(next(), next(), next()).try_normalize() else {
            continue;
        };
        let ray = gtubes_math::Ray::new(org, dir);
        let want = shipped.closest(&ray, 0.0, f32::INFINITY).map(|h| h.t);
        hits += want.is_some() as usize;
        for s in &scenes {
            let got = s.closest(&ray, 0.0, f32::INFINITY).map(|h| h.t);
            match (want, got) {
                (Some(a), Some(b)) => {
                    assert!((a - b).abs() <= 1e-4 * a.max(1.0), "{}", s.variant())
                }
                (None, None) => {}
                other => panic!("{}: {other:?} for {ray:?}", s.variant()),
            }
        }
    }
    assert!(hits > 200, "{hits}");
}

#[test]
fn memory_is_the_array_sizes() {
    for (name, set) in [
        ("demo", gtubes_gen::demo_neuron(1)),
        ("degenerate", degenerate()),
    ] {
        let n = set.len();
        let links = set.stats().links;
        // Links with a visible stump: tangent cone exists and not both radii zero.
        let stumps = (0..n)
            .filter(|&i| {
                let p = set.parent()[i];
                p != gtubes_tubes::NO_PARENT && {
                    let (a, b) = (set.points()[i], set.points()[p as usize]);
                    (a.radius > 0.0 || b.radius > 0.0)
                        && gtubes_geom::TangentCone::new(a, b).is_some()
                }
            })
            .count();
        let kinds = |slots: usize| slots.div_ceil(64) * 12;
        for v in Variant::ALL {
            let m = VariantScene::build(&set, v).unwrap().memory();
            let (geometry, primitives) = match v {
                Variant::CombinedOnTheFly | Variant::CombinedOnTheFlyScalar => (20 * n, n),
                Variant::CombinedPrecomputed => (44 * n, n),
                Variant::SeparateOnTheFly => (16 * n + 8 * stumps + kinds(n + stumps), n + stumps),
                Variant::SeparatePrecomputed => {
                    (16 * n + 40 * stumps + kinds(n + stumps), n + stumps)
                }
            };
            assert_eq!(
                (m.geometry, m.primitives, m.links),
                (geometry, primitives, links),
                "{name} {v}"
            );
            assert!(m.bvh > 0);
            let bpl = (m.geometry + m.bvh) as f64 / links as f64;
            assert_eq!(m.bytes_per_link(), bpl);
        }
    }
}

#[test]
fn names_round_trip_and_bad_names_are_errors() {
    for v in Variant::ALL {
        assert_eq!(v.name().parse::<Variant>().unwrap(), v);
    }
    let e = "separate".parse::<Variant>().unwrap_err().to_string();
    assert!(
        e.contains("unknown variant `separate`") && e.contains("separate-precomputed"),
        "{e}"
    );
}

#[test]
fn empty_scene_builds_and_misses() {
    let set = TubeSet::new(Vec::new(), &[]).unwrap();
    let ray = gtubes_math::Ray::new(Vec3::ZERO, Vec3::Z);
    for v in Variant::ALL {
        let s = VariantScene::build(&set, v).unwrap();
        assert!(s.closest(&ray, 0.0, f32::INFINITY).is_none());
        assert_eq!(s.memory().links, 0);
        assert_eq!(s.memory().bytes_per_link(), 0.0);
    }
}
