//! The compact layout against the `f32` scene of the snapped set and against brute force.

use super::*;
use gtubes_geom::intersect_link;
use gtubes_math::Vec3;
use gtubes_testkit::Rng;

/// A random tube set: `polylines` polylines of `len` points in a unit cube around `center`,
/// scaled by `scale`, some branching off earlier points.
fn random_set(seed: u64, polylines: usize, len: usize, center: Vec3, scale: f32) -> TubeSet {
    let mut rng = Rng::new(seed);
    let mut pts = Vec::new();
    let mut parents: Vec<i64> = Vec::new();
    for _ in 0..polylines {
        let mut p = rng.vec3();
        for k in 0..len {
            let branch = k == 0 && !pts.is_empty() && rng.chance(0.3);
            parents.push(match (k, branch) {
                (0, true) => rng.below(pts.len()) as i64,
                (0, false) => -1,
                _ => pts.len() as i64 - 1,
            });
            p += rng.vec3() * 0.05;
            let r = rng.range(0.002, 0.02);
            pts.push(Sphere::new(center + p * scale, r * scale));
        }
    }
    TubeSet::new(pts, &parents).unwrap()
}

/// Rays from `eye` through a `n`×`n` grid over the bounds' box seen from there.
fn rays(bounds: Aabb, eye: Vec3, n: usize) -> Vec<Ray> {
    let c = bounds.center();
    let e = bounds.extent().max_element();
    let fwd = (c - eye).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let half = 0.6 * e / (c - eye).length();
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let u = (i as f32 + 0.5) / n as f32 * 2.0 - 1.0;
            let v = (j as f32 + 0.5) / n as f32 * 2.0 - 1.0;
            let d = (fwd + right * (u * half) + up * (v * half)).normalize();
            out.push(Ray::new(eye, d));
        }
    }
    out
}

fn test_sets() -> Vec<(&'static str, TubeSet)> {
    vec![
        ("demo", gtubes_gen::demo_neuron(1)),
        ("y-branch", gtubes_gen::y_branch()),
        ("random", random_set(7, 60, 40, Vec3::ZERO, 1.0)),
    ]
}

/// Far (whole scene in view) and near (inside the box) eyes.
fn eyes(b: Aabb) -> [Vec3; 2] {
    let c = b.center();
    let e = b.extent().max_element();
    [
        c + Vec3::new(0.3, 0.4, 2.5) * e,
        c + Vec3::new(0.05, 0.02, 0.3) * e,
    ]
}

/// The key test: the compact scene gives the closest hits (depth, surface, normal) of the
/// `f32` scene of the snapped set, bit for bit, and the same occlusion answers.
#[test]
fn compact_equals_f32_of_the_snapped_set() {
    for (name, set) in test_sets() {
        let compact = CompactScene::build(&set).unwrap();
        let snap = compact.snap();
        let snapped = CompactScene::snap_set(&set, snap.step);
        assert!(snap.max_displacement <= 0.5 * snap.step, "{name}");
        assert!(snap.step >= snap.ulp, "{name}");
        let f32s = Scene::build(&snapped);
        assert_eq!(compact.links(), f32s.links());
        for eye in eyes(f32s.bounds()) {
            let (mut hits, mut ties) = (0, 0);
            for ray in rays(f32s.bounds(), eye, 64) {
                let a = compact.closest(&ray, 0.0, f32::INFINITY);
                let b = f32s.closest(&ray, 0.0, f32::INFINITY);
                match (a, b) {
                    (Some(a), Some(b)) => {
                        hits += 1;
                        assert_eq!(a.t.to_bits(), b.t.to_bits(), "{name} {ray:?}");
                        // Two links hit at exactly the same `t` may come in another order
                        // (the layouts order their leaves apart); the same link gives the
                        // same surface and normal bits.
                        let link_c = (compact.points.sphere(a.slot), compact.parent_sphere(a.slot));
                        let link_f = (
                            f32s.spheres[b.slot as usize],
                            (f32s.parent[b.slot as usize] != NO_PARENT)
                                .then(|| f32s.spheres[f32s.parent[b.slot as usize] as usize]),
                        );
                        if link_c == link_f {
                            assert_eq!(a.surface, b.surface, "{name} {ray:?}");
                            assert_eq!(a.normal, b.normal, "{name} {ray:?}");
                        } else {
                            ties += 1;
                        }
                    }
                    (None, None) => {}
                    (a, b) => panic!("{name} {ray:?}: compact {a:?}, f32 {b:?}"),
                }
                for t_max in [0.5 * a.map_or(1.0, |h| h.t), f32::INFINITY] {
                    assert_eq!(
                        compact.occluded(&ray, 0.0, t_max),
                        f32s.occluded(&ray, 0.0, t_max),
                        "{name} {ray:?} {t_max}"
                    );
                }
            }
            assert!(hits > 50, "{name}: only {hits} hits");
            assert!(ties * 100 <= hits, "{name}: {ties} ties of {hits} hits");
        }
    }
}

/// Packets of eight rays (4 × 2 blocks of primary rays, sharing an eye or each from its own
/// origin, full and partial) get the closest hit of each ray traced alone: the same depth,
/// surface and normal bits; lanes outside the packet stay `None`.
#[test]
fn packets_equal_single_rays() {
    let mut checked = 0;
    for (name, set) in test_sets() {
        let compact = CompactScene::build(&set).unwrap();
        let b = compact.bounds();
        for (e, eye) in eyes(b).into_iter().enumerate() {
            let n = 48;
            let grid = rays(b, eye, n);
            for (p, (i, j)) in (0..n / 4)
                .flat_map(|i| (0..n / 2).map(move |j| (4 * i, 2 * j)))
                .enumerate()
            {
                let mut packet: [Ray; PACKET] =
                    std::array::from_fn(|k| grid[(i + k % 4) * n + j + k / 4]);
                if (p + e) % 5 == 0 {
                    // Separate origins: the walk without the frustum test.
                    for (k, r) in packet.iter_mut().enumerate() {
                        r.origin += Vec3::new(1e-3, -2e-3, 5e-4) * k as f32;
                    }
                }
                let lanes = if p.is_multiple_of(3) {
                    0b1011_0110
                } else {
                    0xff
                };
                let mut got = [None; PACKET];
                compact.closest_packet(&packet, lanes, 0.0, f32::INFINITY, &mut got);
                for (k, ray) in packet.iter().enumerate() {
                    if lanes >> k & 1 == 0 {
                        assert!(got[k].is_none());
                        continue;
                    }
                    let want = compact.closest(ray, 0.0, f32::INFINITY);
                    let key = |h: &Option<Hit>| {
                        h.as_ref().map(|h| {
                            (
                                h.t.to_bits(),
                                h.surface,
                                h.normal.to_array().map(f32::to_bits),
                            )
                        })
                    };
                    assert_eq!(key(&got[k]), key(&want), "{name} {ray:?}");
                    checked += usize::from(want.is_some());
                }
            }
        }
    }
    assert!(checked > 1000, "only {checked} hits");
}

/// Several packets traced as one (`closest_packets`: 4 × 4 centre rays in two registers, and
/// eight registers of a block's jittered samples) get the closest hit of each ray traced alone:
/// the same depth bits, and the same surface and normal where no other piece is hit at the
/// same depth; full and partial lane masks, shared origins (the frustum walk) and separate
/// ones (packet by packet).
#[test]
fn wide_packets_equal_single_rays() {
    fn check<const K: usize>(compact: &CompactScene, grid: &[Ray], n: usize, p: usize) -> usize {
        let mut rng = Rng::new(p as u64 + 17);
        let rays: [[Ray; PACKET]; K] = std::array::from_fn(|r| {
            std::array::from_fn(|k| {
                // Register r: rows 2 r, 2 r + 1 of a 4-wide block (K = 2), or the same 4 × 2
                // pixels again with a small jitter of the direction (K = 8).
                let (i, j) = if K == 2 {
                    (k % 4, 2 * r + k / 4)
                } else {
                    (k % 4, k / 4)
                };
                let (i, j) = ((4 * p) % n + i, (2 * (p / (n / 4))) % n + j);
                let mut ray = grid[(i.min(n - 1)) * n + j.min(n - 1)];
                if K > 2 && r > 0 {
                    let d =
                        ray.dir + Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0) * 2e-3;
                    ray = Ray::new(ray.origin, d.normalize());
                }
                if p % 7 == 3 && r == K - 1 {
                    ray.origin += Vec3::new(1e-3, -2e-3, 5e-4) * k as f32;
                }
                ray
            })
        });
        let all = if K == 8 {
            u64::MAX
        } else {
            (1u64 << (8 * K)) - 1
        };
        let lanes = if p.is_multiple_of(3) {
            all & 0x5a5a_f00f_36c9_ff7e
        } else {
            all
        };
        let mut got = [[None; PACKET]; K];
        compact.closest_packets(&rays, lanes, 0.0, f32::INFINITY, &mut got);
        let mut hits = 0;
        for r in 0..K {
            for k in 0..PACKET {
                if lanes >> (8 * r + k) & 1 == 0 {
                    assert!(got[r][k].is_none());
                    continue;
                }
                let want = compact.closest(&rays[r][k], 0.0, f32::INFINITY);
                let g = &got[r][k];
                assert_eq!(
                    g.map(|h| h.t.to_bits()),
                    want.map(|h| h.t.to_bits()),
                    "{:?}",
                    rays[r][k]
                );
                if let (Some(g), Some(w)) = (g, want) {
                    hits += 1;
                    if g.slot == w.slot {
                        assert_eq!(g.surface, w.surface);
                        assert_eq!(
                            g.normal.to_array().map(f32::to_bits),
                            w.normal.to_array().map(f32::to_bits)
                        );
                    }
                }
            }
        }
        hits
    }
    let mut checked = 0;
    for (_, set) in test_sets() {
        let compact = CompactScene::build(&set).unwrap();
        let b = compact.bounds();
        for eye in eyes(b) {
            let n = 48;
            let grid = rays(b, eye, n);
            for p in 0..(n / 4) * (n / 2) {
                checked += check::<2>(&compact, &grid, n, p);
                if p % 4 == 0 {
                    checked += check::<8>(&compact, &grid, n, p);
                }
            }
        }
    }
    assert!(checked > 2000, "only {checked} hits");
}

/// Against the unsnapped input, depths differ by no more than the snap can move a surface
/// (each sphere moves by at most half a step per coordinate and in radius).
#[test]
fn compact_is_within_the_snap_of_the_input() {
    let set = random_set(11, 40, 30, Vec3::splat(3.0), 2.0);
    let compact = CompactScene::build(&set).unwrap();
    let exact = Scene::build(&set);
    let snap = compact.snap();
    // Three coordinates and the radius, each half a step; slack for grazing rays is not
    // needed on rays that hit both squarely, so those are compared.
    let tol = 32.0 * snap.step;
    let mut compared = 0;
    for ray in rays(exact.bounds(), Vec3::new(3.0, 3.5, 12.0), 64) {
        if let (Some(a), Some(b)) = (
            compact.closest(&ray, 0.0, f32::INFINITY),
            exact.closest(&ray, 0.0, f32::INFINITY),
        ) {
            if a.normal.dot(ray.dir) < -0.3 {
                compared += 1;
                assert!(
                    (a.t - b.t).abs() <= tol + 4.0 * f32::EPSILON * b.t,
                    "{ray:?}: {} vs {}",
                    a.t,
                    b.t
                );
            }
        }
    }
    assert!(compared > 200);
}

/// Quantized boxes lose no hit: random rays at scenes far from the origin and at small scale
/// find exactly the nearest hit a brute-force loop over every link finds.
#[test]
fn quantized_boxes_lose_no_hit_far_and_small() {
    for (seed, center, scale) in [
        (1, Vec3::new(1e4, -1e4, 1e4), 50.0),
        (2, Vec3::new(0.3, 0.2, -0.1), 1e-3),
        (3, Vec3::new(-2e4, 3e4, 5e3), 1e-1),
    ] {
        let set = random_set(seed, 30, 25, center, scale);
        let compact = CompactScene::build(&set).unwrap();
        let snapped = CompactScene::snap_set(&set, compact.snap().step);
        let pts = snapped.points();
        let parent = snapped.parent();
        let mut rng = Rng::new(seed + 100);
        let b = compact.bounds();
        let mut hits = 0;
        for it in 0..4000 {
            // Rays from outside towards random points of the box, some grazing its planes.
            let target = b.min + (b.max - b.min) * (rng.vec3() * 0.5 + Vec3::splat(0.5));
            let mut dir = rng.unit();
            if it % 5 == 0 {
                dir.x = 0.0;
                dir = dir.normalize();
            }
            let origin = target - dir * (2.0 * b.extent().max_element());
            let ray = Ray::new(origin, dir);
            let mut brute = f32::INFINITY;
            for i in 0..pts.len() {
                let pb = match parent[i] {
                    NO_PARENT => None,
                    p => Some(pts[p as usize]),
                };
                if let Some(h) = intersect_link(ray.origin, ray.dir, pts[i], pb, 0.0, brute) {
                    brute = h.t;
                }
            }
            let got = compact.closest(&ray, 0.0, f32::INFINITY).map(|h| h.t);
            match got {
                Some(t) => {
                    hits += 1;
                    assert_eq!(t.to_bits(), brute.to_bits(), "seed {seed} {ray:?}");
                }
                None => assert!(brute.is_infinite(), "seed {seed} {ray:?}: lost {brute}"),
            }
            assert_eq!(
                compact.occluded(&ray, 0.0, f32::INFINITY),
                brute.is_finite(),
                "seed {seed} {ray:?}"
            );
        }
        assert!(hits > 200, "seed {seed}: {hits} hits");
    }
}

/// Transparency sees the same exterior surfaces as the `f32` scene of the snapped set.
#[test]
fn surfaces_equal_the_f32_scene() {
    for (name, set) in test_sets() {
        let compact = CompactScene::build(&set).unwrap();
        let f32s = Scene::build(&CompactScene::snap_set(&set, compact.snap().step));
        let mut scratch = SurfaceScratch::default();
        let mut total = 0;
        for ray in rays(f32s.bounds(), eyes(f32s.bounds())[0], 32) {
            for mode in [SurfaceMode::Sweep, SurfaceMode::Csg] {
                let mut a = Vec::new();
                Traceable::surfaces(
                    &compact,
                    &ray,
                    0.0,
                    f32::INFINITY,
                    mode,
                    &mut scratch,
                    |s| {
                        a.push((s.t, s.entering));
                        true
                    },
                );
                let mut b = Vec::new();
                f32s.surfaces(&ray, 0.0, f32::INFINITY, mode, &mut scratch, |s| {
                    b.push((s.t, s.entering));
                    true
                });
                assert_eq!(a, b, "{name} {ray:?} {mode:?}");
                total += a.len();
            }
        }
        assert!(total > 100, "{name}: {total} surfaces");
    }
}

/// Colours, opacities and materials follow their points through the re-layout: the hit
/// records equal the `f32` scene's.
#[test]
fn attributes_follow_the_points() {
    let set = random_set(5, 20, 20, Vec3::ZERO, 1.0);
    let n = set.len();
    let set = set
        .with_colors((0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.2]).collect())
        .unwrap()
        .with_opacity((0..n).map(|i| (i % 5) as f32 / 4.0).collect())
        .unwrap()
        .with_materials((0..n).map(|i| (i % 3) as u16).collect())
        .unwrap();
    let compact = CompactScene::build(&set).unwrap();
    let f32s = Scene::build(&CompactScene::snap_set(&set, compact.snap().step));
    assert!(compact.has_transparency());
    assert_eq!(compact.material_count(), 3);
    assert_eq!(compact.memory().attributes, f32s.memory().attributes);
    let mut hits = 0;
    for ray in rays(f32s.bounds(), eyes(f32s.bounds())[0], 48) {
        if let (Some(a), Some(b)) = (
            compact.closest(&ray, 0.0, f32::INFINITY),
            f32s.closest(&ray, 0.0, f32::INFINITY),
        ) {
            hits += 1;
            assert_eq!(
                (a.color, a.alpha, a.material, a.u),
                (b.color, b.alpha, b.material, b.u)
            );
        }
    }
    assert!(hits > 30, "{hits} hits");
}

/// `memory()` counts exactly the bytes the arrays hold, and the layout is compact.
#[test]
fn memory_is_the_allocated_bytes() {
    let set = random_set(9, 200, 50, Vec3::ZERO, 1.0);
    let compact = CompactScene::build(&set).unwrap();
    let m = compact.memory();
    let (points, nodes) = compact.allocated();
    assert_eq!(m.geometry, points);
    assert_eq!(m.bvh, nodes);
    let f32m = Scene::build(&set).memory();
    assert_eq!(m.links, f32m.links);
    assert!(
        m.bytes_per_link() < 0.6 * f32m.bytes_per_link(),
        "{} vs {}",
        m.bytes_per_link(),
        f32m.bytes_per_link()
    );
}

/// A scene of one point (no link) and one of no point at all.
#[test]
fn tiny_scenes() {
    let one = TubeSet::new(vec![Sphere::new(Vec3::new(1.0, 2.0, 3.0), 0.5)], &[-1]).unwrap();
    let c = CompactScene::build(&one).unwrap();
    let hit = c
        .closest(
            &Ray::new(Vec3::new(1.0, 2.0, 10.0), -Vec3::Z),
            0.0,
            f32::INFINITY,
        )
        .unwrap();
    assert_eq!(hit.t, 6.5);
    let none = CompactScene::build(&TubeSet::default()).unwrap();
    assert!(none
        .closest(&Ray::new(Vec3::ZERO, Vec3::Z), 0.0, f32::INFINITY)
        .is_none());
}

fn file_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gtscene-c-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The demo neuron with colours, opacities and materials: every section has data.
fn attributed_set() -> TubeSet {
    let set = gtubes_gen::demo_neuron(3);
    let n = set.len();
    set.with_colors((0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.2]).collect())
        .unwrap()
        .with_opacity((0..n).map(|i| 0.5 + (i % 3) as f32 / 6.0).collect())
        .unwrap()
        .with_materials((0..n).map(|i| (i % 3) as u16).collect())
        .unwrap()
}

/// Every field of the closest hit of rays from both eyes, as bits (`None`: a miss), and the
/// occlusion answers: the depth buffer and shading inputs of a frame.
pub(super) fn trace_bits(s: &CompactScene, b: Aabb) -> Vec<Option<[u32; 11]>> {
    let mut out = Vec::new();
    for eye in eyes(b) {
        for ray in rays(b, eye, 40) {
            let h = s.closest(&ray, 0.0, f32::INFINITY);
            assert_eq!(s.occluded(&ray, 0.0, f32::INFINITY), h.is_some());
            out.push(h.map(|h| {
                [
                    h.t.to_bits(),
                    h.normal.x.to_bits(),
                    h.normal.y.to_bits(),
                    h.normal.z.to_bits(),
                    h.color[0].to_bits(),
                    h.color[1].to_bits(),
                    h.color[2].to_bits(),
                    h.slot,
                    h.u.to_bits(),
                    h.alpha.to_bits(),
                    u32::from(h.material),
                ]
            }));
        }
    }
    assert!(out.iter().filter(|h| h.is_some()).count() > 100);
    out
}

/// A saved compact scene maps back (no build) and traces bit for bit like the in-memory one:
/// the same depth buffer, hits and shading inputs; its extras, figures and checksums hold.
#[test]
fn compact_file_round_trips_bit_for_bit() {
    let d = file_dir("round");
    let set = attributed_set();
    let c = CompactScene::build(&set).unwrap();
    let extras = crate::SceneExtras {
        meta: b"{\"x\": 2}".to_vec(),
        outline: set.points()[..4].to_vec(),
    };
    let p = d.join("c.gtscene");
    c.save(&p, &extras).unwrap();
    assert!(crate::is_scene_file(&p));
    assert_eq!(
        crate::scene_file_version(&p).unwrap(),
        crate::COMPACT_VERSION
    );
    let (m, back) = CompactScene::open(&p).unwrap();
    assert!(m.is_mapped() && !c.is_mapped());
    assert_eq!(back, extras);
    assert_eq!(m.memory(), c.memory());
    assert_eq!(m.snap(), c.snap());
    assert_eq!(m.stats(), c.stats());
    assert_eq!((m.points(), m.links()), (c.points(), c.links()));
    assert_eq!(
        (m.bounds().min, m.bounds().max),
        (c.bounds().min, c.bounds().max)
    );
    assert_eq!((m.material_count(), m.has_transparency()), (3, true));
    assert_eq!(trace_bits(&m, c.bounds()), trace_bits(&c, c.bounds()));
    crate::verify_scene_file(&p).unwrap();
    // The f32 reader refuses it by its layout, naming both.
    let e = Scene::open(&p).err().unwrap().to_string();
    assert!(e.contains("compact layout (version 4)"), "{e}");
    // An empty scene too.
    let q = d.join("empty.gtscene");
    let empty = CompactScene::build(&TubeSet::default()).unwrap();
    empty.save(&q, &crate::SceneExtras::default()).unwrap();
    let (e, _) = CompactScene::open(&q).unwrap();
    assert_eq!((e.points(), e.links()), (0, 0));
    assert!(e
        .closest(&Ray::new(Vec3::ZERO, Vec3::X), 0.0, f32::INFINITY)
        .is_none());
    let _ = std::fs::remove_dir_all(&d);
}

/// Each way a compact file can be damaged (truncated, extended, another version, a flipped
/// header bit, and section data that would send a query out of bounds or round a cycle) gives
/// an error naming the file and the problem, never a crash; a flipped data byte the open does
/// not read is found by the full check.
#[test]
fn damaged_compact_files_are_refused_with_the_problem_named() {
    let d = file_dir("bad");
    let set = attributed_set();
    let c = CompactScene::build(&set).unwrap();
    assert!(c.stats().near_predecessors > 0);
    let good = d.join("good.gtscene");
    c.save(&good, &crate::SceneExtras::default()).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let t = file::read_table(&good, &bytes).unwrap();
    let sec = |i: usize| t.sections[i].offset as usize;
    let expect = |name: &str, b: &[u8], want: &str| {
        let p = d.join(name);
        std::fs::write(&p, b).unwrap();
        let e = CompactScene::open(&p)
            .err()
            .unwrap_or_else(|| panic!("{name} opened"))
            .to_string();
        assert!(e.starts_with(&p.display().to_string()), "{e}");
        assert!(e.contains(want), "{name}: {e}");
    };
    let hl = file::header_len();
    for (cut, want) in [
        (5, "wrong magic"),
        (14, "truncated"),
        (200, "truncated"),
        (hl + 3, "truncated"),
        (sec(file::OFFSETS) + 40, "truncated"),
        (bytes.len() - 1, "truncated"),
    ] {
        expect(&format!("cut{cut}"), &bytes[..cut], want);
    }
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0; 64]);
    expect("longer", &longer, "extended");
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&5u32.to_le_bytes());
    expect("version", &b, "version 5; this gtubes reads versions 1");
    // Versions 2 and 3 (32-byte block headers, separate exception and near tables):
    // refused, to be built again.
    for v in [2u32, 3] {
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&v.to_le_bytes());
        expect(
            &format!("version{v}"),
            &b,
            &format!(
                "version {v}; this gtubes reads versions 1 (f32 layout) and 4 (compact layout) \
                 (build the scene again"
            ),
        );
    }
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&1u32.to_le_bytes());
    expect(
        "f32",
        &b,
        "f32 layout (version 1), read as one in the compact layout",
    );
    for at in [24, 44, 100, 113, 130, hl - 5] {
        let mut b = bytes.clone();
        b[at] ^= 0x08;
        expect(&format!("flip{at}"), &b, "header checksum mismatch");
    }
    // Section data the open checks (the header intact).
    let put = |name: &str, at: usize, v: &[u8], want: &str| {
        let mut b = bytes.clone();
        b[at..at + v.len()].copy_from_slice(v);
        expect(name, &b, want);
    };
    let root = sec(file::NODES);
    let (child_base, leaf_base) = (root + 68, root + 72);
    assert!(c.nodes[0].internal != 0, "the root has internal children");
    put(
        "child",
        child_base,
        &(1u32 << 30).to_le_bytes(),
        "out of range",
    );
    put(
        "cycle",
        child_base,
        &0u32.to_le_bytes(),
        "children after their parent",
    );
    put("wrap", child_base, &u32::MAX.to_le_bytes(), "out of range");
    let leafy = (0..c.nodes.len())
        .find(|&i| c.nodes[i].counts != 0)
        .expect("a node with leaves");
    let size = std::mem::size_of::<QNode>();
    let lb = sec(file::NODES) + size * leafy + 72;
    put("leaf", lb, &(c.points() as u32).to_le_bytes(), "leaf child");
    put(
        "leafwrap",
        lb,
        &(u32::MAX - 2).to_le_bytes(),
        "out of range",
    );
    let _ = leaf_base;
    // A leaf of 15 slots past the last: the leaf counts (a nibble each) at byte 64.
    let counts = sec(file::NODES) + size * leafy + 64;
    let mut b = bytes.clone();
    b[counts..counts + 4].copy_from_slice(&0xFFFF_FFFFu32.to_le_bytes());
    b[lb..lb + 4].copy_from_slice(&(c.points() as u32 - 8).to_le_bytes());
    expect("long-leaf", &b, "leaf child");
    // The block header: origin f32[3] (a NaN first coordinate marks a wide block, its index
    // in the second's bits), the stream offset u32, the codes u64.
    let blk = sec(file::BLOCKS);
    let mut wide = f32::NAN.to_le_bytes().to_vec();
    wide.extend_from_slice(&7u32.to_le_bytes());
    put(
        "wide",
        blk,
        &wide,
        "point block 0: wide block 7 out of range",
    );
    put(
        "base",
        blk + 12,
        &(u32::MAX - 1).to_le_bytes(),
        "point block 0: predecessor entries",
    );
    put(
        "prev0",
        blk + 16,
        &0u64.to_le_bytes(),
        "slot 0 has the previous slot",
    );
    // A root's or an explicit predecessor's 4-byte entry sent past the last slot.
    let far = (0..c.points() as u32)
        .find(|&s| {
            let p = c.points.parent(s);
            p == NO_PARENT || (i64::from(p) - i64::from(s)).abs() > 32767
        })
        .expect("a root");
    let mut at = None;
    c.points.footprint(far, |a, off, len| {
        if a == 3 {
            at = Some((off, len));
        }
    });
    let (off, len) = at.unwrap();
    assert_eq!(len, 4);
    put(
        "far",
        sec(file::PREDECESSORS) + off,
        &(c.points() as u32 + 5).to_le_bytes(),
        &format!("explicit predecessor {} out of range", c.points() + 5),
    );
    // A flipped byte in the offsets is a value, not checked on open; the full check finds it.
    let mut b = bytes.clone();
    b[sec(file::OFFSETS) + 17] ^= 0x40;
    let p = d.join("offsets.gtscene");
    std::fs::write(&p, &b).unwrap();
    assert!(CompactScene::open(&p).is_ok());
    let e = crate::verify_scene_file(&p).unwrap_err().to_string();
    assert!(
        e.contains("point offsets section") && e.contains("checksum mismatch"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The bucketed compact build (buckets of 64 links: dozens of buckets, predecessors in other
/// buckets) gives the in-memory compact build's depth buffer and occlusion, bit for bit where
/// both chose the same grid (every set here), the same hit's colour, opacity and material
/// unless two surfaces meet at exactly that depth; the file verifies and its figures agree.
#[test]
fn bucketed_compact_build_equals_the_in_memory_one() {
    let d = file_dir("bucketed");
    let sets = [
        ("attributed", attributed_set()),
        ("branching", gtubes_gen::branching_polyline(3000, 7)),
        ("random", random_set(7, 60, 40, Vec3::splat(100.0), 3.0)),
    ];
    for (name, set) in &sets {
        let mem = CompactScene::build(set).unwrap();
        let p = d.join(format!("{name}.gtscene"));
        let extras = crate::SceneExtras {
            meta: b"{}".to_vec(),
            outline: set.points()[..2].to_vec(),
        };
        let built = CompactScene::build_bucketed(
            &set.into(),
            &SceneOptions::default(),
            64,
            &p,
            |_| extras.clone(),
            &|_, _, _| {},
        )
        .unwrap();
        assert!(built.buckets > 20, "{name}: {} buckets", built.buckets);
        crate::verify_scene_file(&p).unwrap();
        let (bk, back) = CompactScene::open(&p).unwrap();
        assert_eq!(back, extras);
        assert_eq!(built.compact, Some((bk.snap(), bk.stats())));
        assert_eq!(built.memory, bk.memory());
        assert_eq!(bk.snap().step, mem.snap().step, "{name}: another grid");
        assert_eq!(bk.snap().max_displacement, mem.snap().max_displacement);
        assert_eq!((bk.points(), bk.links()), (mem.points(), mem.links()));
        assert_eq!(
            (bk.bounds().min, bk.bounds().max),
            (mem.bounds().min, mem.bounds().max)
        );
        assert_eq!(bk.material_count(), mem.material_count());
        let b = mem.bounds();
        let (mut hits, mut shaded) = (0, 0);
        for eye in eyes(b) {
            for ray in rays(b, eye, 48) {
                let x = mem.closest(&ray, 0.0, f32::INFINITY);
                let y = bk.closest(&ray, 0.0, f32::INFINITY);
                assert_eq!(x.map(|h| h.t.to_bits()), y.map(|h| h.t.to_bits()), "{name}");
                assert_eq!(
                    mem.occluded(&ray, 0.0, f32::INFINITY),
                    bk.occluded(&ray, 0.0, f32::INFINITY)
                );
                if let (Some(x), Some(y)) = (x, y) {
                    hits += 1;
                    if x.surface == y.surface && x.u == y.u {
                        shaded += 1;
                        assert_eq!(
                            (x.color, x.alpha, x.material, x.normal),
                            (y.color, y.alpha, y.material, y.normal),
                            "{name}"
                        );
                    }
                }
            }
        }
        assert!(
            hits > 150 && shaded > hits / 2,
            "{name}: {hits} hits, {shaded} shaded"
        );
    }
    // A full disk mid-write and a bad input leave no file behind.
    let set = &sets[0].1;
    let p = d.join("fail.gtscene");
    for fail in [0, 5000] {
        let e = bucketed::build(
            &set.into(),
            &SceneOptions::default(),
            64,
            &p,
            |_| crate::SceneExtras::default(),
            &|_, _, _| {},
            Some(fail),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("No space left"), "{e}");
    }
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|f| f.starts_with("fail"))
        .collect();
    assert!(names.is_empty(), "{names:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A compact file read in parts (`CompactFile`): the top subtrees count every point once, the
/// part that keeps everything traces as the mapped compact scene (every hit field, bit for
/// bit, but the slot), and a part keeps exactly the links whose box meets a test box (brute
/// force over the decoded links).
#[test]
fn compact_parts_trace_as_the_mapped_scene_and_keep_the_brute_force_links() {
    let d = file_dir("part");
    let set = attributed_set();
    let c = CompactScene::build(&set).unwrap();
    let p = d.join("c.gtscene");
    c.save(&p, &crate::SceneExtras::default()).unwrap();
    let f = CompactFile::open(&p).unwrap();
    let n = f.scene().points();
    let top = f.top(n as u64 / 40);
    assert_eq!(top.iter().map(|t| t.count).sum::<u64>(), n as u64);
    assert!(
        top.len() > 10
            && top
                .iter()
                .all(|t| t.count <= n as u64 / 40 || t.count <= 15)
    );
    let whole = f
        .part(|_| true, |_| true, &SceneOptions::default())
        .unwrap();
    assert_eq!(whole.slots.len(), n);
    assert!(whole.transparent);
    assert_eq!(whole.scene.links(), c.links());
    let b = c.bounds();
    let mut hits = 0;
    for eye in eyes(b) {
        for ray in rays(b, eye, 40) {
            let want = f.scene().closest(&ray, 0.0, f32::INFINITY);
            let got = whole.scene.closest(&ray, 0.0, f32::INFINITY);
            assert_eq!(want.is_some(), got.is_some());
            if let (Some(w), Some(g)) = (want, got) {
                hits += 1;
                let bits = |h: &Hit| {
                    [
                        h.t.to_bits(),
                        h.normal.x.to_bits(),
                        h.normal.y.to_bits(),
                        h.normal.z.to_bits(),
                        h.color[0].to_bits(),
                        h.color[1].to_bits(),
                        h.color[2].to_bits(),
                        h.u.to_bits(),
                        h.alpha.to_bits(),
                        u32::from(h.material),
                    ]
                };
                assert_eq!(bits(&w), bits(&g));
            }
        }
    }
    assert!(hits > 100, "{hits} hits");
    // A box around a corner of the scene: the kept links are those whose box meets it.
    let e = b.extent();
    let corner = Aabb::new(b.min, b.min + e * 0.45);
    let meets = |x: &Aabb| {
        x.min.x <= corner.max.x
            && x.min.y <= corner.max.y
            && x.min.z <= corner.max.z
            && x.max.x >= corner.min.x
            && x.max.y >= corner.min.y
            && x.max.z >= corner.min.z
    };
    let part = f.part(meets, meets, &SceneOptions::default()).unwrap();
    let pts = &f.scene().points;
    let brute: Vec<u32> = (0..n as u32)
        .filter(|&s| {
            let ps = (pts.parent(s) != NO_PARENT).then(|| pts.sphere(pts.parent(s)));
            meets(&gtubes_geom::link_bounds(pts.sphere(s), ps))
        })
        .collect();
    assert!(
        !brute.is_empty() && brute.len() < n / 2,
        "{} of {n}",
        brute.len()
    );
    assert_eq!(part.slots, brute);
    assert!(part.touched_bytes > 0 && part.touched_bytes <= whole.touched_bytes);
    // Whole 4 KiB pages of the file.
    assert!(whole.touched_bytes <= f.file_bytes().next_multiple_of(4096));
    let _ = std::fs::remove_dir_all(&d);
}

/// Slots that follow their predecessor in `leaves` laid out one after the other.
fn prev_links(leaves: &[Vec<u32>], tail: Option<u32>, pred: impl Fn(u32) -> u32) -> usize {
    let mut last = tail;
    let mut count = 0;
    for &s in leaves.iter().flatten() {
        count += usize::from(last == Some(pred(s)));
        last = Some(s);
    }
    count
}

/// The leaf chains: parallel lines cut into leaves that each hold one or two links of every
/// line become runs continuing from leaf to leaf (here the identity is the input index).
#[test]
fn chained_leaves_continue_their_runs() {
    // Lines of 100 points: point `100 l + k` follows `100 l + k - 1`.
    let pred = |s: u32| {
        if s.is_multiple_of(100) {
            NO_PARENT
        } else {
            s - 1
        }
    };
    let id = |s: u32| s;
    // Three leaves of a node, sorted by first point: each holds points k, k+1 of lines 0 and 1.
    let leaves = vec![
        vec![1, 2, 101, 102],
        vec![3, 4, 103, 104],
        vec![5, 105, 106],
    ];
    let got = chain(leaves.clone(), None, id, pred);
    assert_eq!(
        got,
        vec![
            vec![101, 102, 1, 2],
            vec![3, 4, 103, 104],
            vec![105, 106, 5]
        ]
    );
    assert_eq!(prev_links(&leaves, None, pred), 5);
    assert_eq!(prev_links(&got, None, pred), 7);
    // A tail before the node: the leaf continuing it goes first, that run first.
    let got = chain(leaves.clone(), Some(100), id, pred);
    assert_eq!(got[0], vec![101, 102, 1, 2]);
    let got = chain(leaves, Some(2), id, pred);
    assert_eq!(got[0], vec![3, 4, 103, 104]);
    // Random nodes: every leaf keeps its slots, every run its order, and no slot that
    // followed its predecessor stops doing so inside its leaf; the chains gain links.
    let mut rng = Rng::new(5);
    let mut gained = 0;
    for _ in 0..500 {
        let lines = 1 + rng.below(6) as u32;
        let mut pts: Vec<u32> = (0..lines)
            .flat_map(|l| {
                let k0 = 1 + rng.below(20) as u32;
                let len = 1 + rng.below(12) as u32;
                (k0..k0 + len).map(move |k| 100 * l + k)
            })
            .collect();
        // Deal consecutive stretches of the points to leaves of at most 15 slots.
        let mut leaves: Vec<Vec<u32>> = Vec::new();
        while !pts.is_empty() {
            let take = (1 + rng.below(4)).min(pts.len());
            let at = rng.below(leaves.len() + 1);
            let stretch: Vec<u32> = pts.drain(..take).collect();
            match leaves.get_mut(at) {
                Some(l) if l.len() + stretch.len() <= 15 => l.extend(stretch),
                _ => leaves.push(stretch),
            }
        }
        for l in &mut leaves {
            l.sort();
        }
        leaves.sort_by_key(|l| l[0]);
        let got = chain(leaves.clone(), None, id, pred);
        let mut a: Vec<Vec<u32>> = leaves
            .iter()
            .map(|l| {
                let mut l = l.clone();
                l.sort();
                l
            })
            .collect();
        let mut b: Vec<Vec<u32>> = got
            .iter()
            .map(|l| {
                let mut l = l.clone();
                l.sort();
                l
            })
            .collect();
        a.sort();
        b.sort();
        assert_eq!(a, b, "{leaves:?} -> {got:?}");
        let inside = |ls: &[Vec<u32>]| {
            ls.iter()
                .map(|l| l.windows(2).filter(|w| pred(w[1]) == w[0]).count())
                .sum::<usize>()
        };
        assert_eq!(inside(&got), inside(&leaves), "{leaves:?} -> {got:?}");
        let (before, after) = (
            prev_links(&leaves, None, pred),
            prev_links(&got, None, pred),
        );
        assert!(after >= before, "{leaves:?} -> {got:?}");
        gained += after - before;
    }
    assert!(gained > 100, "chains gained only {gained} links");
}

/// Parallel lines close together (as stream-var's): leaves mix several lines, so the leaf
/// chains reorder runs.
fn parallel_lines() -> TubeSet {
    let mut rng = Rng::new(11);
    let (mut pts, mut parents) = (Vec::new(), Vec::<i64>::new());
    for l in 0..48 {
        let o = Vec3::new((l % 8) as f32 * 0.02, (l / 8) as f32 * 0.02, 0.0);
        for k in 0..120 {
            parents.push(if k == 0 { -1 } else { pts.len() as i64 - 1 });
            let jitter = rng.vec3() * 0.002;
            pts.push(Sphere::new(
                o + Vec3::new(0.0, 0.0, k as f32 * 0.01) + jitter,
                0.003,
            ));
        }
    }
    TubeSet::new(pts, &parents).unwrap()
}

/// Every slot of a compact scene (in memory, read back from its file, and bucketed) holds one
/// snapped input point with that point's snapped predecessor (or none): the multisets of
/// (sphere, decoded predecessor's sphere) pairs equal the input's snapped to the scene's grid,
/// whatever order the leaf chains gave the slots and whichever code (`PREV`, near, explicit)
/// a predecessor got.
#[test]
fn every_slot_keeps_its_point_and_its_predecessor() {
    let d = file_dir("chains");
    // (-0 and +0 are one coordinate: `+ 0.0` makes both +0.)
    let bits =
        |s: Sphere| [s.center.x, s.center.y, s.center.z, s.radius].map(|x| (x + 0.0).to_bits());
    let mut sets = test_sets();
    sets.push(("parallel", parallel_lines()));
    sets.push(("branching", gtubes_gen::branching_polyline(3000, 7)));
    for (name, set) in &sets {
        let mem = CompactScene::build(set).unwrap();
        // The (sphere, predecessor's sphere) pairs of the input snapped to `step`.
        let want = |step: f32| {
            let snapped = CompactScene::snap_set(set, step);
            let (sp, par) = (snapped.points(), snapped.parent());
            let mut v: Vec<_> = (0..sp.len())
                .map(|i| {
                    let p = (par[i] != NO_PARENT).then(|| bits(sp[par[i] as usize]));
                    (bits(sp[i]), p)
                })
                .collect();
            v.sort();
            v
        };
        let pairs = |c: &CompactScene| {
            let pts = &c.points;
            let mut v: Vec<_> = (0..c.points() as u32)
                .map(|s| {
                    let p = pts.parent(s);
                    assert!(p == NO_PARENT || p < c.points() as u32, "{name}: slot {s}");
                    (
                        bits(pts.sphere(s)),
                        (p != NO_PARENT).then(|| bits(pts.sphere(p))),
                    )
                })
                .collect();
            v.sort();
            v
        };
        assert_eq!(pairs(&mem), want(mem.snap().step), "{name}: in memory");
        let p = d.join(format!("{name}.gtscene"));
        mem.save(&p, &crate::SceneExtras::default()).unwrap();
        let (back, _) = CompactScene::open(&p).unwrap();
        assert_eq!(pairs(&back), want(mem.snap().step), "{name}: read back");
        if mem.points() > 200 {
            let q = d.join(format!("{name}-bucketed.gtscene"));
            CompactScene::build_bucketed(
                &set.into(),
                &SceneOptions::default(),
                64,
                &q,
                |_| crate::SceneExtras::default(),
                &|_, _, _| {},
            )
            .unwrap();
            let (bk, _) = CompactScene::open(&q).unwrap();
            assert_eq!(pairs(&bk), want(bk.snap().step), "{name}: bucketed");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The layout is depth first by sibling groups: under every node, the descendant nodes fill one
/// range of the node array and the leaves' slots one range of slots (what keeps a ray's path
/// and a link's neighbours together in memory; the breadth-first order had neither). (A bucketed
/// file keeps it inside each bucket; its top region stays breadth first.)
#[test]
fn subtrees_are_contiguous() {
    /// First, last and count of a set of indices.
    type Range = (u32, u32, u32);
    /// The ranges of the descendant nodes and of the slots under node `i` (and under each
    /// node below it, pushed first).
    fn walk(nodes: &[QNode], i: usize, ranges: &mut Vec<(Range, Range)>) {
        let (mut n, mut s) = ((u32::MAX, 0u32, 0u32), (u32::MAX, 0u32, 0u32));
        let add = |r: &mut Range, lo: u32, hi: u32, c: u32| {
            *r = (r.0.min(lo), r.1.max(hi), r.2 + c);
        };
        for k in 0..8 {
            if nodes[i].live() >> k & 1 == 0 {
                continue;
            }
            let c = nodes[i].child(k);
            if c.count > 0 {
                add(&mut s, c.index, c.index + c.count - 1, c.count);
            } else {
                walk(nodes, c.index as usize, ranges);
                let (dn, ds) = *ranges.last().unwrap();
                add(&mut n, c.index, c.index, 1);
                if dn.2 > 0 {
                    add(&mut n, dn.0, dn.1, dn.2);
                }
                add(&mut s, ds.0, ds.1, ds.2);
            }
        }
        ranges.push((n, s));
    }
    let check = |name: &str, c: &CompactScene| {
        let mut ranges = Vec::new();
        walk(&c.nodes, 0, &mut ranges);
        assert!(ranges.len() > 20, "{name}: only {} nodes", ranges.len());
        for &(n, s) in &ranges {
            if n.2 > 0 {
                assert_eq!(n.1 - n.0 + 1, n.2, "{name}: descendant nodes {n:?}");
            }
            assert_eq!(s.1 - s.0 + 1, s.2, "{name}: slots {s:?}");
        }
    };
    check(
        "demo",
        &CompactScene::build(&gtubes_gen::demo_neuron(1)).unwrap(),
    );
    let random = random_set(5, 200, 60, Vec3::splat(2.0), 1.0);
    check("random", &CompactScene::build(&random).unwrap());
}
