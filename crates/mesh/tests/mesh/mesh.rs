//! The tessellation against the exact tube: counts, vertices on the surface, closedness, the
//! triangle BVH against brute force, depth against the tube renderer, and the files.

use gtubes_geom::hull_distance;
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_mesh::{tessellate, Mesh, MeshScene, Quality};
use gtubes_tubes::{TubeSet, NO_PARENT};
use std::collections::HashMap;

fn single_link() -> TubeSet {
    let pts = vec![
        Sphere::new(Vec3::new(0.0, 0.0, 0.0), 1.0),
        Sphere::new(Vec3::new(3.0, 1.0, -0.5), 0.6),
    ];
    TubeSet::new(pts, &[-1, 0]).unwrap()
}

/// The same tubes with the point order reversed: predecessors now come after their children.
fn reversed(set: &TubeSet) -> TubeSet {
    let n = set.len();
    let pts: Vec<Sphere> = set.points().iter().rev().copied().collect();
    let parent: Vec<i64> = set
        .parent()
        .iter()
        .rev()
        .map(|&p| {
            if p == NO_PARENT {
                -1
            } else {
                (n - 1 - p as usize) as i64
            }
        })
        .collect();
    TubeSet::new(pts, &parent).unwrap()
}

fn has_stump(a: Sphere, b: Sphere) -> bool {
    let l = (b.center - a.center).length();
    let dr = b.radius - a.radius;
    l > 0.0 && (l - dr) * (l + dr) > 0.0 && (a.radius > 0.0 || b.radius > 0.0)
}

/// What the tessellator must have made for each point, in its order: (point, is_sphere, first
/// vertex, vertex count, first triangle, triangle count).
fn parts(set: &TubeSet, q: Quality) -> Vec<(usize, bool, usize, usize, usize, usize)> {
    let (mut v, mut t) = (0, 0);
    let mut out = Vec::new();
    for i in 0..set.len() {
        if q.sphere_stacks() > 0 && set.points()[i].radius > 0.0 {
            let (nv, nt) = (
                q.vertices_per_sphere() as usize,
                q.triangles_per_sphere() as usize,
            );
            out.push((i, true, v, nv, t, nt));
            v += nv;
            t += nt;
        }
        let p = set.parent()[i];
        if p != NO_PARENT && has_stump(set.points()[p as usize], set.points()[i]) {
            let (nv, nt) = (
                q.vertices_per_link() as usize,
                q.triangles_per_link() as usize,
            );
            out.push((i, false, v, nv, t, nt));
            v += nv;
            t += nt;
        }
    }
    out
}

fn qualities() -> Vec<Quality> {
    vec![
        Quality::PAPER,
        Quality::VTK12,
        Quality::new(7, 3, true).unwrap(),
        Quality::new(5, 2, false).unwrap(),
    ]
}

#[test]
fn triangle_counts_per_sphere_and_link() {
    let one = single_link();
    let y = gtubes_gen::y_branch();
    for (q, per_sphere, per_link) in [
        (Quality::PAPER, 960, 124),
        (Quality::VTK12, 0, 24),
        (Quality::new(7, 3, true).unwrap(), 2 * 6 * 2, 4 * 7 - 4),
        (Quality::new(5, 2, false).unwrap(), 2 * 4, 10),
    ] {
        let m = tessellate(&one, q).unwrap();
        assert_eq!(m.triangles.len(), 2 * per_sphere + per_link, "{q:?}");
        let m = tessellate(&y, q).unwrap();
        assert_eq!(m.triangles.len(), 5 * per_sphere + 4 * per_link, "{q:?}");
        assert_eq!(m.stumps, 4);
        assert_eq!(m.positions.len(), m.normals.len());
        assert_eq!(m.positions.len(), m.colors.len());
    }
    // One sphere inside the other: the link is the bigger sphere, no stump.
    let inside = TubeSet::new(
        vec![
            Sphere::new(Vec3::ZERO, 2.0),
            Sphere::new(Vec3::X * 0.5, 1.0),
        ],
        &[-1, 0],
    )
    .unwrap();
    let m = tessellate(&inside, Quality::PAPER).unwrap();
    assert_eq!((m.triangles.len(), m.stumps, m.spheres), (2 * 960, 0, 2));
}

#[test]
fn every_vertex_is_on_the_exact_surface() {
    let poly = gtubes_gen::branching_polyline(300, 11);
    for set in [single_link(), gtubes_gen::y_branch(), reversed(&poly), poly] {
        for q in qualities() {
            let m = tessellate(&set, q).unwrap();
            let ps = parts(&set, q);
            let (last_v, last_t) = ps.last().map(|p| (p.2 + p.3, p.4 + p.5)).unwrap_or((0, 0));
            assert_eq!((m.positions.len(), m.triangles.len()), (last_v, last_t));
            for &(i, sphere, v0, nv, t0, nt) in &ps {
                let b = set.points()[i];
                // f32 positions: a vertex is rounded to the grid of its coordinates, so the
                // tolerance is relative to the radius plus two ulps of the coordinates.
                let grid = |c: Vec3| 2.4e-7 * c.abs().max_element();
                for v in v0..v0 + nv {
                    let (p, n) = (m.positions[v], m.normals[v]);
                    assert!((n.length() - 1.0).abs() < 1e-5);
                    if sphere {
                        let d = (p - b.center).length() - b.radius;
                        assert!(
                            d.abs() < 1e-5 * b.radius + grid(p),
                            "sphere {i}: off by {d}"
                        );
                        assert!((n - (p - b.center) / b.radius).length() < 1e-4);
                    } else {
                        let a = set.points()[set.parent()[i] as usize];
                        let r = a.radius.max(b.radius);
                        let d = hull_distance(p, a, b);
                        assert!(
                            d.abs() < 1e-5 * r + grid(p),
                            "link {i}: vertex {v} off by {d}"
                        );
                        // Ring 0 lies on sphere a, ring 1 on sphere b (the tangent circles).
                        let s = if v - v0 < nv / 2 { a } else { b };
                        let ds = (p - s.center).length() - s.radius;
                        assert!(
                            ds.abs() < 2e-5 * r + grid(p),
                            "link {i}: ring off its sphere by {ds}"
                        );
                        // The normal is the sphere's there.
                        if s.radius > 1e-3 {
                            assert!((n - (p - s.center) / s.radius).length() < 1e-3);
                        }
                    }
                }
                for t in &m.triangles[t0..t0 + nt] {
                    assert!(t.iter().all(|&k| (v0..v0 + nv).contains(&(k as usize))));
                }
            }
        }
    }
}

/// Each undirected edge in exactly two triangles, once in each direction (closed, consistently
/// oriented). Components share no vertices, so this checks every sphere and stump on its own.
fn closed(m: &Mesh) -> bool {
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a, b)).or_default() += 1;
        }
    }
    edges
        .iter()
        .all(|(&(a, b), &c)| c == 1 && edges.get(&(b, a)) == Some(&1))
}

/// Signed volume (divergence theorem): positive when the triangles face outward.
fn volume(m: &Mesh) -> f64 {
    m.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[test]
fn meshes_with_caps_and_spheres_are_closed_and_face_outward() {
    for set in [single_link(), gtubes_gen::y_branch()] {
        for q in [Quality::PAPER, Quality::new(7, 3, true).unwrap()] {
            let m = tessellate(&set, q).unwrap();
            assert!(closed(&m), "{q:?}");
            // Exact volumes of the pieces; the inscribed polyhedra hold a little less.
            let mut exact = 0.0f64;
            for (i, s) in set.points().iter().enumerate() {
                exact += 4.0 / 3.0 * std::f64::consts::PI * (s.radius as f64).powi(3);
                if set.parent()[i] != NO_PARENT {
                    let a = set.points()[set.parent()[i] as usize];
                    let (l, dr) = (
                        (s.center - a.center).length() as f64,
                        (s.radius - a.radius) as f64,
                    );
                    let sg = (l * l - dr * dr).sqrt();
                    let (r0, r1) = (a.radius as f64 * sg / l, s.radius as f64 * sg / l);
                    let h = l - s.radius as f64 * dr / l + a.radius as f64 * dr / l;
                    exact += std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1);
                }
            }
            let v = volume(&m);
            let lo = if q == Quality::PAPER { 0.97 } else { 0.5 };
            assert!(
                v > lo * exact && v < exact,
                "{q:?}: volume {v} vs exact {exact}"
            );
        }
    }
    // Without caps and spheres the stumps are open tubes, as VTK's tube filter leaves them.
    assert!(!closed(
        &tessellate(&single_link(), Quality::VTK12).unwrap()
    ));
}

#[test]
fn triangle_bvh_equals_brute_force() {
    let set = gtubes_gen::branching_polyline(120, 3);
    let q = Quality::new(8, 4, true).unwrap();
    let links = set.stats().links;
    let scene = MeshScene::build(tessellate(&set, q).unwrap(), links).unwrap();
    let bb = scene.bounds();
    let (c, ext) = (bb.center(), bb.extent());
    let mut rng = gtubes_gen::Pcg32::new(99);
    let mut hits = 0;
    for i in 0..4000 {
        let org = c + ext
            * Vec3::new(
                rng.range(-0.8, 0.8),
                rng.range(-0.8, 0.8),
                rng.range(-0.8, 0.8),
            );
        let dir = if i % 2 == 0 {
            rng.unit_vector()
        } else {
            // At a control point: the tubes are thin against their bounds.
            let k = rng.below(set.len() as u32) as usize;
            (set.points()[k].center + rng.unit_vector() * 0.5 - org).normalize()
        };
        let ray = Ray::new(org, dir);
        let got = scene.closest(&ray, 0.0, f32::INFINITY).map(|h| h.t);
        let sr = gtubes_mesh::triangle::ShearedRay::new(&ray);
        let mut want: Option<f32> = None;
        for slot in 0..scene.triangles() as u32 {
            let [a, b, c] = scene.corners(slot);
            if let Some((t, _)) = sr.intersect(a, b, c, 0.0, want.unwrap_or(f32::INFINITY)) {
                want = Some(t);
            }
        }
        assert_eq!(got, want, "ray {i}");
        hits += want.is_some() as usize;
    }
    assert!(
        hits > 1000,
        "only {hits} hits: the test rays miss the scene"
    );
}

#[test]
fn mesh_depth_approaches_the_tube_depth() {
    let set = gtubes_gen::y_branch();
    let links = set.stats().links;
    let tubes = gtubes_scene::Scene::build(&set);
    let cam = gtubes_render::Camera::fit(tubes.bounds(), 96, 96, 40.0);
    let exact = gtubes_render::render(&tubes, &cam, &Default::default());
    let r_max = 1.0f32;
    let mut last = (f32::INFINITY, usize::MAX);
    for n in [6u32, 12, 24, 48] {
        let q = Quality::new(n, n / 2, true).unwrap();
        let scene = MeshScene::build(tessellate(&set, q).unwrap(), links).unwrap();
        let f = gtubes_render::render(&scene, &cam, &Default::default());
        let (mut worst, mut missed) = (0.0f32, 0);
        for i in 0..f.depth.len() {
            let (dt, dm) = (exact.depth[i], f.depth[i]);
            if dm.is_finite() {
                assert!(
                    dt.is_finite(),
                    "n={n}: the mesh sticks out of the tube at pixel {i}"
                );
                // Inscribed: never in front of the exact surface.
                assert!(
                    dm >= dt - 1e-4 * dt,
                    "n={n}: mesh {dm} in front of tube {dt}"
                );
            }
            let nd = Vec3::from_slice(&exact.normal[3 * i..3 * i + 3])
                .dot(cam.ray(i as u32 % 96, i as u32 / 96).dir)
                .abs();
            if dt.is_finite() && nd > 0.5 {
                if dm.is_finite() {
                    worst = worst.max(dm - dt);
                } else {
                    missed += 1;
                }
            }
        }
        // Facets sit at most r(1 - cos α) inside the surface, α the angular half-size of a
        // facet (π/n round a stump, < 4.5/n across a sphere cell); seen at |cos| > 0.5 that is
        // twice as far along the ray, and pieces meet at joints: allow twice that again.
        let bound = 4.0 * r_max * (1.0 - (4.5 / n as f32).cos()) + 1e-4;
        assert!(worst <= bound, "n={n}: depth error {worst} > {bound}");
        assert!(
            worst < last.0 && missed <= last.1,
            "n={n}: no better than n/2"
        );
        last = (worst, missed);
    }
    assert_eq!(last.1, 0, "facing pixels still missed at 48 sides");
}

/// Vertices (position, normal), colours and faces of a PLY file.
type Ply = (Vec<[f32; 6]>, Vec<[u8; 3]>, Vec<[u32; 3]>);

/// A minimal binary PLY reader: header counts, then the records.
fn read_ply(bytes: &[u8]) -> Ply {
    let end = b"end_header\n";
    let h = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&bytes[..h]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    let count = |name: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {name} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let mut at = h;
    let f32_at = |b: &[u8], k: usize| f32::from_le_bytes(b[k..k + 4].try_into().unwrap());
    let (mut vs, mut cs, mut fs) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..nv {
        vs.push([0, 1, 2, 3, 4, 5].map(|k| f32_at(bytes, at + 4 * k)));
        cs.push([bytes[at + 24], bytes[at + 25], bytes[at + 26]]);
        at += 27;
    }
    for _ in 0..nf {
        assert_eq!(bytes[at], 3);
        fs.push([0, 1, 2].map(|k| {
            u32::from_le_bytes(bytes[at + 1 + 4 * k..at + 5 + 4 * k].try_into().unwrap())
        }));
        at += 13;
    }
    assert_eq!(at, bytes.len(), "trailing bytes");
    (vs, cs, fs)
}

#[test]
fn ply_and_obj_round_trip() {
    let set = gtubes_gen::y_branch();
    let m = tessellate(&set, Quality::new(6, 3, true).unwrap()).unwrap();
    let mut buf = Vec::new();
    gtubes_mesh::write_ply(&mut buf, &m, "test").unwrap();
    let (vs, cs, fs) = read_ply(&buf);
    assert_eq!((vs.len(), fs.len()), (m.positions.len(), m.triangles.len()));
    assert_eq!(fs, m.triangles);
    for (i, v) in vs.iter().enumerate() {
        assert_eq!(v[..3], m.positions[i].to_array());
        assert_eq!(v[3..], m.normals[i].to_array());
        assert_eq!(cs[i][..], m.colors[i][..3]);
    }
    let mut obj = Vec::new();
    gtubes_mesh::write_obj(&mut obj, &m, "test").unwrap();
    let obj = String::from_utf8(obj).unwrap();
    let n = |p: &str| obj.lines().filter(|l| l.starts_with(p)).count();
    assert_eq!(
        (n("v "), n("vn "), n("f ")),
        (m.positions.len(), m.normals.len(), m.triangles.len())
    );
    assert!(obj.lines().any(|l| l.starts_with("f 1//1 ")));
}

#[test]
fn bad_paths_name_the_file() {
    let m = tessellate(&single_link(), Quality::VTK12).unwrap();
    let e = gtubes_mesh::save("/nonexistent-dir/out.ply".as_ref(), &m, "")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent-dir/out.ply") && e.contains("cannot write"),
        "{e}"
    );
    let e = gtubes_mesh::save("mesh.stl".as_ref(), &m, "")
        .unwrap_err()
        .to_string();
    assert!(e.contains("mesh.stl") && e.contains(".ply"), "{e}");
    assert!(!std::path::Path::new("mesh.stl").exists());
}
