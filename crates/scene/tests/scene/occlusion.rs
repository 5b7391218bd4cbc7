//! `Traceable::occluded_leaving` (the any-hit query of opaque shadow and AO rays, which skips the
//! piece the ray leaves) against two references: a brute-force scan that lists every hit of
//! every piece of every link in input order, and `occluded_leaving_by_closest` (the any-hit
//! probe followed by closest hits stepping over the piece), for the tube scene and the compact
//! layout. Rays leave random hit points outward, from the offset origin the renderers use and
//! from the hit point itself (where rounding makes the ray meet its own piece again).

use gtubes_gen::{branching_polyline, demo_neuron, Pcg32};
use gtubes_geom::{intersect_link, Surface};
use gtubes_math::{Ray, Vec3};
use gtubes_scene::{occluded_leaving_by_closest, CompactScene, Scene, SceneOptions, Traceable};
use gtubes_tubes::{TubeSet, NO_PARENT};

/// Every hit `(t, link, surface)` with `0 < t < t_max` of every link of `set`, in input order.
fn all_hits(set: &TubeSet, ray: &Ray, t_max: f32) -> Vec<(f32, u32, Surface)> {
    let mut out = Vec::new();
    for i in 0..set.len() {
        let a = set.points()[i];
        let p = set.parent()[i];
        let b = (p != NO_PARENT).then(|| set.points()[p as usize]);
        let mut t0 = 0.0;
        while let Some(h) = intersect_link(ray.origin, ray.dir, a, b, t0, t_max) {
            out.push((h.t, i as u32, h.surface));
            t0 = h.t;
        }
    }
    out
}

/// Outward rays from random hits: (ray, t_max, slot, surface of the hit left).
fn leaving_rays<S: Traceable>(s: &S, n: usize, seed: u64) -> Vec<(Ray, f32, u32, Surface)> {
    let b = s.bounds();
    let (c, rad) = ((b.min + b.max) * 0.5, (b.max - b.min).length() * 0.5);
    let mut rng = Pcg32::new(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let aim = b.min + (b.max - b.min) * Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let from = c + rng.unit_vector() * (rad * 1.5);
        let Some(h) = s.closest(&Ray::new(from, aim - from), 0.0, f32::INFINITY) else {
            continue;
        };
        // A direction on the normal's side, some of them grazing.
        let mut d = rng.unit_vector();
        if d.dot(h.normal) < 0.0 {
            d = -d;
        }
        if out.len() % 5 == 0 {
            d = (d - h.normal * d.dot(h.normal) * 0.999).normalize();
        }
        // The renderers' offset (`spawn.rs`), or none at all (self hits by rounding).
        let eps = (h.position.abs().max_element() + h.t) / 524_288.0;
        let origin = match out.len() % 3 {
            0 => h.position,
            _ => h.position + h.normal * eps,
        };
        let t_max = match out.len() % 4 {
            0 => f32::INFINITY,
            1 => rad * 0.2 * rng.f32(),
            _ => rad * rng.f32(),
        };
        out.push((Ray { origin, dir: d }, t_max, h.slot, h.surface));
    }
    out
}

#[test]
fn occluded_leaving_matches_brute_force_and_the_closest_walk() {
    let sets = [demo_neuron(3), branching_polyline(300, 7)];
    for (k, set) in sets.iter().enumerate() {
        let opts = SceneOptions {
            keep_input_index: true,
            ..SceneOptions::default()
        };
        let scene = Scene::build_with(set, &opts);
        let (mut yes, mut no, mut own) = (0, 0, 0);
        for (ray, t_max, slot, surface) in leaving_rays(&scene, 1500, 11 + k as u64) {
            let link = scene.point_of(slot).unwrap();
            let hits = all_hits(set, &ray, t_max);
            let brute = hits.iter().any(|&(_, i, s)| (i, s) != (link, surface));
            own += hits.iter().any(|&(_, i, s)| (i, s) == (link, surface)) as usize;
            let got = scene.occluded_leaving(&ray, t_max, slot, surface);
            let walk = occluded_leaving_by_closest(&scene, &ray, t_max, slot, surface);
            assert_eq!(got, brute, "set {k} ray {ray:?} t_max {t_max}: brute force");
            assert_eq!(got, walk, "set {k} ray {ray:?} t_max {t_max}: closest walk");
            assert_eq!(
                Traceable::occluded_leaving(&scene, &ray, t_max, slot, surface),
                got
            );
            yes += got as usize;
            no += !got as usize;
        }
        // Both answers, and rays that met their own piece again, were all tested.
        assert!(yes > 60 && no > 200, "set {k}: {yes} occluded, {no} open");
        assert!(own > 0, "set {k}: no ray met its own piece again");
    }
}

#[test]
fn compact_occluded_leaving_matches_the_closest_walk() {
    for (k, set) in [demo_neuron(5), branching_polyline(300, 9)]
        .iter()
        .enumerate()
    {
        let compact = CompactScene::from_scene(&Scene::build(set)).unwrap();
        let (mut yes, mut no) = (0, 0);
        for (ray, t_max, slot, surface) in leaving_rays(&compact, 1000, 21 + k as u64) {
            let got = compact.occluded_leaving(&ray, t_max, slot, surface);
            let walk = occluded_leaving_by_closest(&compact, &ray, t_max, slot, surface);
            assert_eq!(got, walk, "set {k} ray {ray:?} t_max {t_max}");
            yes += got as usize;
            no += !got as usize;
        }
        assert!(yes > 40 && no > 200, "set {k}: {yes} occluded, {no} open");
    }
}

/// The packet query answers each lane as the single-ray query does: packets of rays leaving
/// neighbouring hits toward one direction (a directional light's shadow rays) and of random
/// rays, with some lanes left out.
#[test]
fn occluded_leaving_packet_matches_single_rays() {
    use gtubes_scene::PACKET;
    let set = demo_neuron(8);
    let scene = Scene::build(&set);
    let mut rays = leaving_rays(&scene, 800, 31);
    // Every other packet: the directions replaced by one light direction where it leaves
    // outward (the hit normal is not kept, so flip toward the old direction's side).
    let light = Vec3::new(0.3, 0.8, -0.5).normalize();
    for (k, r) in rays.iter_mut().enumerate() {
        if (k / PACKET).is_multiple_of(2) && r.0.dir.dot(light) > 0.2 {
            r.0.dir = light;
        }
    }
    let mut yes = 0;
    for (p, chunk) in rays.chunks_exact(PACKET).enumerate() {
        let lanes = if p % 3 == 0 { 0b1011_0111 } else { 0xff };
        let prays: [Ray; PACKET] = std::array::from_fn(|i| chunk[i].0);
        let t_max: [f32; PACKET] = std::array::from_fn(|i| chunk[i].1);
        let from: [(u32, Surface); PACKET] = std::array::from_fn(|i| (chunk[i].2, chunk[i].3));
        let got = scene.occluded_leaving_packet(&prays, lanes, &t_max, &from);
        let want = (0..PACKET).fold(0u32, |m, i| {
            let hit = lanes >> i & 1 == 1
                && scene.occluded_leaving(&prays[i], t_max[i], from[i].0, from[i].1);
            m | (hit as u32) << i
        });
        assert_eq!(
            got, want,
            "packet {p}: {got:08b} vs one at a time {want:08b}"
        );
        let dflt = Traceable::occluded_leaving_packet(&scene, &prays, lanes, &t_max, &from);
        assert_eq!(dflt, want);
        yes += want.count_ones();
    }
    assert!(yes > 30, "only {yes} occluded lanes");
}
