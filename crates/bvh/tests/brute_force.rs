//! Traversal against brute force over spheres, degenerate inputs, and thread-count determinism.

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_math::{Aabb, Ray, Sphere, Vec3};
use gtubes_testkit::Rng;

/// Nearest ray-sphere hit in `(t_min, t_max)`.
fn hit(ray: &Ray, s: &Sphere, t_min: f32, t_max: f32) -> Option<f32> {
    let oc = ray.origin - s.center;
    let b = oc.dot(ray.dir);
    let disc = b * b - (oc.length_squared() - s.radius * s.radius);
    if disc < 0.0 {
        return None;
    }
    let q = disc.sqrt();
    [-b - q, -b + q]
        .into_iter()
        .find(|&t| t > t_min && t < t_max)
}

fn brute(ray: &Ray, s: &[Sphere], t_max: f32) -> Option<(f32, usize)> {
    let mut best: Option<(f32, usize)> = None;
    for (i, sp) in s.iter().enumerate() {
        if let Some(t) = hit(ray, sp, 0.0, best.map_or(t_max, |b| b.0)) {
            best = Some((t, i));
        }
    }
    best
}

fn spheres(rng: &mut Rng, n: usize, r: f32) -> Vec<Sphere> {
    (0..n)
        .map(|_| Sphere::new(rng.vec3(), r * (0.2 + rng.signed().abs())))
        .collect()
}

fn boxes(s: &[Sphere]) -> Vec<Aabb> {
    s.iter().map(|s| Aabb::sphere(s.center, s.radius)).collect()
}

/// Random rays: from outside, from inside the cloud (inside boxes), and axis-parallel ones.
fn ray(rng: &mut Rng, k: usize, s: &[Sphere]) -> Ray {
    let o = match k % 3 {
        0 => rng.vec3() * 3.0,
        1 => s[k % s.len()].center,
        _ => rng.vec3(),
    };
    let mut d = rng.vec3();
    match k % 5 {
        0 => d = [Vec3::X, -Vec3::Y, Vec3::Z, -Vec3::X][k / 5 % 4],
        1 => d.x = 0.0,
        2 => d.z = -0.0,
        _ => {}
    }
    if d.length() < 1e-3 {
        d = Vec3::Y;
    }
    Ray::new(o, d)
}

/// Both node widths: 8-wide AVX2 (where the CPU has it) and the 4-wide fallback.
fn widths(opts: &BuildOptions) -> [BuildOptions; 2] {
    [true, false].map(|wide8| BuildOptions {
        wide8,
        ..opts.clone()
    })
}

/// The width a build with `opts` must have on this CPU.
fn expected_width(opts: &BuildOptions) -> usize {
    #[cfg(target_arch = "x86_64")]
    if opts.wide8 && is_x86_feature_detected!("avx2") {
        return 8;
    }
    let _ = opts;
    4
}

fn check_against_brute(n: usize, r: f32, opts: &BuildOptions, seed: u64) {
    for o in widths(opts) {
        check_width(n, r, &o, seed);
    }
}

fn check_width(n: usize, r: f32, opts: &BuildOptions, seed: u64) {
    let mut rng = Rng::new(seed);
    let s = spheres(&mut rng, n, r);
    check_set(&s, opts, &mut rng, 3000);
}

/// Builds over the spheres' boxes, validates, and checks `rays` random rays against brute force.
fn check_set(s: &[Sphere], opts: &BuildOptions, rng: &mut Rng, rays: usize) {
    let b = boxes(s);
    let bvh = Bvh::build(&b, opts);
    assert_eq!(bvh.width(), expected_width(opts));
    bvh.validate(&b).unwrap();
    for k in 0..rays {
        let ray = ray(rng, k, s);
        let t_far = if k % 7 == 0 { 0.5 } else { f32::INFINITY };
        let want = brute(&ray, s, t_far);
        let mut got: Option<(f32, usize)> = None;
        bvh.closest(&ray, 0.0, t_far, |first, count, t_max| {
            for slot in first..first + count {
                let p = bvh.order()[slot as usize] as usize;
                if let Some(t) = hit(&ray, &s[p], 0.0, *t_max) {
                    *t_max = t;
                    got = Some((t, p));
                }
            }
        });
        assert_eq!(
            got.map(|g| g.0),
            want.map(|w| w.0),
            "closest, ray {k}: {ray:?}"
        );
        let any = bvh.any(&ray, 0.0, t_far, |first, count, t_max| {
            (first..first + count).any(|slot| {
                hit(&ray, &s[bvh.order()[slot as usize] as usize], 0.0, t_max).is_some()
            })
        });
        assert_eq!(any, want.is_some(), "any, ray {k}: {ray:?}");
    }
}

#[test]
fn closest_and_any_match_brute_force() {
    check_against_brute(2000, 0.03, &BuildOptions::default(), 1);
    check_against_brute(
        500,
        0.2,
        &BuildOptions {
            max_leaf: 1,
            traversal_cost: 1.0,
            bins: 32,
            ..Default::default()
        },
        2,
    );
    check_against_brute(
        300,
        0.01,
        &BuildOptions {
            max_leaf: 4,
            traversal_cost: 0.5,
            bins: 2,
            ..Default::default()
        },
        3,
    );
}

/// The clustered top (`src/cluster.rs`, inputs of at least 32k boxes) and the plain binned SAH
/// (`clustered_top: false`): valid trees and brute-force hits on a uniform cloud, on random
/// walks (streamline-like, one cell holding many more boxes than a group), and on a cloud with
/// half its spheres at one point (a cluster whose centroids cannot be split).
#[test]
fn clustered_top_matches_brute_force() {
    let mut rng = Rng::new(11);
    let n = 40_000;
    let cloud = spheres(&mut rng, n, 0.004);
    let mut walks = Vec::with_capacity(n);
    while walks.len() < n {
        let mut p = rng.vec3();
        for _ in 0..400 {
            p += rng.vec3() * 0.01;
            walks.push(Sphere::new(p, 0.003));
        }
    }
    walks.truncate(n);
    let mut lumped = spheres(&mut rng, n, 0.004);
    for s in lumped.iter_mut().step_by(2) {
        s.center = Vec3::new(0.25, -0.5, 0.125);
    }
    for (set, seed) in [(cloud, 12), (walks, 13), (lumped, 14)] {
        for clustered_top in [true, false] {
            let opts = BuildOptions {
                clustered_top,
                ..Default::default()
            };
            for o in widths(&opts) {
                check_set(&set, &o, &mut Rng::new(seed), 400);
            }
        }
    }
}

#[test]
fn every_ray_is_tested_against_every_box_it_crosses() {
    for opts in widths(&BuildOptions::default()) {
        grazing(&opts);
    }
}

fn grazing(opts: &BuildOptions) {
    // Thin grazing boxes: `any` with a never-true closure must visit every box the ray overlaps.
    let mut rng = Rng::new(9);
    let b: Vec<Aabb> = (0..3000)
        .map(|_| {
            let c = rng.vec3();
            let e = Vec3::new(rng.signed().abs() * 0.1, 0.0, rng.signed().abs() * 1e-4);
            Aabb::new(c - e, c + e)
        })
        .collect();
    let bvh = Bvh::build(&b, opts);
    assert_eq!(bvh.width(), expected_width(opts));
    bvh.validate(&b).unwrap();
    for k in 0..500 {
        // Rays along x exactly through a box's plane y = c.y.
        let target = b[k * 5];
        let o = Vec3::new(-3.0, target.min.y, target.center().z);
        let ray = Ray {
            origin: o,
            dir: Vec3::X,
        };
        let mut seen = vec![false; b.len()];
        bvh.any(&ray, 0.0, f32::INFINITY, |first, count, _| {
            for slot in first..first + count {
                seen[bvh.order()[slot as usize] as usize] = true;
            }
            false
        });
        assert!(seen[k * 5], "ray {k} missed the box it grazes");
        for (i, bx) in b.iter().enumerate() {
            if bx.intersect(&ray, f32::INFINITY).is_some() && bx.min.z < o.z && o.z < bx.max.z {
                assert!(seen[i], "ray {k} skipped box {i}");
            }
        }
    }
}

#[test]
fn degenerate_inputs() {
    for opts in widths(&BuildOptions::default()) {
        degenerate(&opts);
    }
}

fn degenerate(opts: &BuildOptions) {
    let opts = opts.clone();
    // No primitives.
    let bvh = Bvh::build(&[], &opts);
    bvh.validate(&[]).unwrap();
    assert!(bvh.is_empty() && bvh.bounds().is_empty());
    let ray = Ray::new(Vec3::ZERO, Vec3::X);
    assert!(!bvh.any(&ray, 0.0, f32::INFINITY, |_, _, _| true));
    bvh.closest(&ray, 0.0, f32::INFINITY, |_, _, _| panic!("no leaves"));
    // One primitive.
    let one = [Aabb::sphere(Vec3::new(2.0, 0.0, 0.0), 0.5)];
    let bvh = Bvh::build(&one, &opts);
    bvh.validate(&one).unwrap();
    assert!(bvh.any(&ray, 0.0, f32::INFINITY, |f, c, _| (f, c) == (0, 1)));
    // Identical boxes (identical centroids): must terminate with bounded depth.
    let same = vec![Aabb::sphere(Vec3::ONE, 0.1); 50_000];
    let bvh = Bvh::build(&same, &opts);
    bvh.validate(&same).unwrap();
    // Empty, NaN and mixed boxes.
    let mut rng = Rng::new(4);
    let mut mixed: Vec<Aabb> = (0..5000).map(|_| Aabb::sphere(rng.vec3(), 0.01)).collect();
    for i in (0..mixed.len()).step_by(3) {
        mixed[i] = Aabb::EMPTY;
    }
    mixed[1] = Aabb::new(Vec3::splat(f32::NAN), Vec3::ONE);
    mixed[2] = Aabb::new(Vec3::ONE, Vec3::ZERO);
    let bvh = Bvh::build(&mixed, &opts);
    bvh.validate(&mixed).unwrap();
    let all_empty = vec![Aabb::EMPTY; 100];
    let bvh = Bvh::build(&all_empty, &opts);
    bvh.validate(&all_empty).unwrap();
    assert!(!bvh.any(&ray, 0.0, f32::INFINITY, |_, _, _| true));
    // Exponentially spaced centroids: the worst case for SAH depth.
    let expo: Vec<Aabb> = (0..2000)
        .map(|i| Aabb::sphere(Vec3::new(1.02f32.powi(i), 0.0, 0.0), 1e-3))
        .collect();
    let bvh = Bvh::build(
        &expo,
        &BuildOptions {
            max_leaf: 1,
            ..opts.clone()
        },
    );
    bvh.validate(&expo).unwrap();
    // Points (zero-size boxes), hit by an axis ray through them.
    let pts: Vec<Aabb> = (0..100)
        .map(|i| Aabb::new(Vec3::new(i as f32, 0.0, 0.0), Vec3::new(i as f32, 0.0, 0.0)))
        .collect();
    let bvh = Bvh::build(&pts, &opts);
    bvh.validate(&pts).unwrap();
    let mut n = 0;
    bvh.any(
        &Ray {
            origin: Vec3::new(-1.0, 0.0, 0.0),
            dir: Vec3::X,
        },
        0.0,
        f32::INFINITY,
        |_, c, _| {
            n += c;
            false
        },
    );
    assert_eq!(n, 100);
}

#[test]
fn drop_order_and_memory() {
    for opts in widths(&BuildOptions::default()) {
        memory(&opts);
    }
}

fn memory(opts: &BuildOptions) {
    let mut rng = Rng::new(5);
    let b: Vec<Aabb> = (0..10_000)
        .map(|_| Aabb::sphere(rng.vec3(), 0.01))
        .collect();
    let mut bvh = Bvh::build(&b, opts);
    let with = bvh.memory_bytes();
    let slot_boxes: Vec<Aabb> = bvh.order().iter().map(|&i| b[i as usize]).collect();
    bvh.drop_order();
    assert_eq!(with - bvh.memory_bytes(), 4 * b.len());
    let node_bytes = if bvh.width() == 8 { 224 } else { 112 };
    assert_eq!(bvh.memory_bytes(), bvh.node_count() * node_bytes);
    bvh.validate(&slot_boxes).unwrap();
    assert!(
        bvh.memory_bytes() < 20 * b.len(),
        "{} B for {} boxes",
        bvh.memory_bytes(),
        b.len()
    );
}

#[test]
fn same_tree_for_any_thread_count() {
    for opts in widths(&BuildOptions::default()) {
        same_tree(&opts);
    }
}

fn same_tree(opts: &BuildOptions) {
    let mut rng = Rng::new(6);
    // Large enough for parallel binning and parallel subtrees.
    let b: Vec<Aabb> = (0..200_000)
        .map(|_| Aabb::sphere(rng.vec3(), 0.003))
        .collect();
    let build = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| Bvh::build(&b, opts))
    };
    let (a, c) = (build(1), build(2));
    assert_eq!(a.order(), c.order());
    assert_eq!(a.node_count(), c.node_count());
    for (x, y) in a.nodes().iter().zip(c.nodes()) {
        assert_eq!(x.child, y.child);
        assert_eq!(format!("{:?}", x.planes), format!("{:?}", y.planes));
    }
    assert_eq!(a.nodes8().len(), c.nodes8().len());
    for (x, y) in a.nodes8().iter().zip(c.nodes8()) {
        assert_eq!(x.child, y.child);
        assert_eq!(format!("{:?}", x.planes), format!("{:?}", y.planes));
    }
}

/// `Bvh::build_fn` (boxes computed on demand, the scene's path) gives the tree `Bvh::build`
/// gives for the array of the same boxes, empty ones included.
#[test]
fn build_fn_equals_build() {
    for opts in widths(&BuildOptions::default()) {
        let mut rng = Rng::new(7);
        let b: Vec<Aabb> = (0..100_000)
            .map(|i| {
                if i % 97 == 0 {
                    Aabb::EMPTY
                } else {
                    Aabb::sphere(rng.vec3(), 0.003)
                }
            })
            .collect();
        let x = Bvh::build(&b, &opts);
        let y = Bvh::build_fn(b.len(), |i| b[i], &opts);
        assert_eq!(format!("{x:?}"), format!("{y:?}"));
    }
}
