//! Build and trace benchmark on streamline-like input: 10k random walks of 100 steps in
//! [-1, 1]^3, tube radius 0.002, one box per segment (1M boxes). Rays are a 1000 x 1000 pinhole
//! camera; the leaf test is a ray-sphere test against each segment's end sphere, which stands in
//! for the tube intersector (it is inside the segment box, so traversal work is realistic or
//! pessimistic).
//!
//! `cargo run --release -p gtubes-bvh --example bvh_bench [-- walks steps max_leaf traversal_cost bins]`

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_math::{Aabb, Ray, Vec3};
use gtubes_testkit::Rng;
use rayon::prelude::*;
use std::time::Instant;

/// Process CPU time (user + system) in seconds, from /proc (Linux); 0 elsewhere.
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: f32| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (walks, steps) = (arg(0, 10_000.0) as usize, arg(1, 100.0) as usize);
    let d = BuildOptions::default();
    let opts = BuildOptions {
        max_leaf: arg(2, d.max_leaf as f32) as u32,
        traversal_cost: arg(3, d.traversal_cost),
        bins: arg(4, d.bins as f32) as u32,
        ..d.clone()
    };
    let r = 0.002;
    let mut rng = Rng::new(1);
    let mut spheres = Vec::with_capacity(walks * steps);
    let mut boxes = Vec::with_capacity(walks * steps);
    for _ in 0..walks {
        let mut p = rng.vec3();
        let mut dir = rng.vec3().normalize_or(Vec3::X);
        for _ in 0..steps {
            dir = (dir + 0.3 * rng.vec3()).normalize_or(Vec3::X);
            let q = (p + 0.01 * dir).clamp(Vec3::splat(-1.0), Vec3::splat(1.0));
            boxes.push(Aabb::sphere(p, r).union(&Aabb::sphere(q, r)));
            spheres.push((q, r));
            p = q;
        }
    }
    let n = boxes.len();
    println!(
        "{n} boxes, {opts:?}, {} rayon threads",
        rayon::current_num_threads()
    );

    let mut builds = Vec::new();
    let mut bvh = None;
    for _ in 0..5 {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let b = Bvh::build(&boxes, &opts);
        builds.push((t0.elapsed().as_secs_f64(), cpu_seconds() - c0));
        bvh = Some(b);
    }
    let mut bvh = bvh.unwrap();
    bvh.validate(&boxes).unwrap();
    builds.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (bw, bc) = builds[builds.len() / 2];
    let nodes_bytes = bvh.memory_bytes() - 4 * bvh.order().len();
    // Reorder into slot order, as the scene does.
    let spheres: Vec<(Vec3, f32)> = bvh.order().iter().map(|&i| spheres[i as usize]).collect();
    bvh.drop_order();
    println!(
        "build: median {bw:.3} s wall, {bc:.3} s CPU; {} nodes, {:.2} B/prim of nodes, {:.2} prims per node",
        bvh.node_count(),
        nodes_bytes as f64 / n as f64,
        n as f64 / bvh.node_count() as f64
    );

    let res = 1000;
    let eye = Vec3::new(0.0, 0.0, 3.5);
    let rays: Vec<Ray> = (0..res * res)
        .map(|k| {
            let (x, y) = ((k % res) as f32 + 0.5, (k / res) as f32 + 0.5);
            let t = Vec3::new(x / res as f32 * 2.4 - 1.2, 1.2 - y / res as f32 * 2.4, 0.0);
            Ray::new(eye, t - eye)
        })
        .collect();
    let trace = |ray: &Ray| -> f32 {
        let mut t_hit = f32::INFINITY;
        bvh.closest(ray, 0.0, f32::INFINITY, |first, count, t_max| {
            for (c, r) in &spheres[first as usize..(first + count) as usize] {
                let oc = ray.origin - *c;
                let b = oc.dot(ray.dir);
                let disc = b * b - (oc.length_squared() - r * r);
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 && t < *t_max {
                        *t_max = t;
                        t_hit = t;
                    }
                }
            }
        });
        t_hit
    };
    let tested = std::sync::atomic::AtomicUsize::new(0);
    for ray in rays.iter().step_by(97) {
        let mut n = 0;
        bvh.closest(ray, 0.0, f32::INFINITY, |_, c, _| n += c as usize);
        tested.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
    println!(
        "primitives tested per ray (ignoring hits): {:.1}",
        tested.into_inner() as f64 / rays.iter().step_by(97).count() as f64
    );
    for (name, par) in [("1 thread", false), ("all threads", true)] {
        let mut runs = Vec::new();
        let mut hits = 0;
        for _ in 0..5 {
            let (t0, c0) = (Instant::now(), cpu_seconds());
            hits = if par {
                rays.par_chunks(4096)
                    .map(|c| c.iter().filter(|r| trace(r).is_finite()).count())
                    .sum()
            } else {
                rays.iter().filter(|r| trace(r).is_finite()).count()
            };
            runs.push((t0.elapsed().as_secs_f64(), cpu_seconds() - c0));
        }
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (w, c) = runs[runs.len() / 2];
        println!(
            "trace {name}: median {:.2} Mrays/s wall ({w:.3} s, {c:.3} s CPU, {:.2} Mrays/CPU-s), {hits} hits",
            rays.len() as f64 / w / 1e6,
            rays.len() as f64 / c.max(1e-9) / 1e6,
        );
    }
}
