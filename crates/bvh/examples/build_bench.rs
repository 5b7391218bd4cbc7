//! Build-only benchmark on a raw box file (little-endian `f32` `min.xyz, max.xyz` per box), so
//! builder changes can be timed on real scenes without the rest of the pipeline.
//!
//! `cargo run --release -p gtubes-bvh --example build_bench -- FILE [builds threads max_leaf traversal_cost bins wide8]`
//! (`wide8` 0 forces the 4-wide tree; default 1: 8-wide where the CPU has AVX2)

use gtubes_bvh::{decode_child, BuildOptions, Bvh, Child};
use gtubes_math::{Aabb, Vec3};
use std::hash::Hasher;
use std::time::Instant;

/// `fmt::Write` into a hasher: hashes `Debug` output without building the string.
struct HashWrite(std::collections::hash_map::DefaultHasher);
impl std::fmt::Write for HashWrite {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.write(s.as_bytes());
        Ok(())
    }
}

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

/// SAH cost of an 8-wide tree relative to its root box: `C_t` (`ct`, per node visit) times the
/// area of every inner node plus the primitive count times the area of every leaf, over the
/// root's area (half-areas; the collapse's own cost model).
fn sah8(bvh: &Bvh, ct: f64) -> f64 {
    let nodes = bvh.nodes8();
    let ha = |b: &Aabb| {
        let e = b.max - b.min;
        (e.x * e.y + e.y * e.z + e.z * e.x) as f64
    };
    let root = ha(&bvh.bounds());
    let mut cost = ct * root;
    for n in nodes {
        for (i, &c) in n.child.iter().enumerate() {
            let b = Aabb::new(
                Vec3::new(n.planes[0][i], n.planes[2][i], n.planes[4][i]),
                Vec3::new(n.planes[1][i], n.planes[3][i], n.planes[5][i]),
            );
            match decode_child(c) {
                Child::Empty => {}
                Child::Inner(_) => cost += ct * ha(&b),
                Child::Leaf { count, .. } => cost += count as f64 * ha(&b),
            }
        }
    }
    cost / root
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = a.first() else {
        eprintln!("usage: build_bench FILE [builds threads max_leaf traversal_cost bins]");
        return;
    };
    let arg = |i: usize, d: f32| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let bytes = std::fs::read(path).expect("box file");
    let f: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let boxes: Vec<Aabb> = f
        .chunks_exact(6)
        .map(|c| Aabb::new(Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5])))
        .collect();
    let d = BuildOptions::default();
    let opts = BuildOptions {
        max_leaf: arg(3, d.max_leaf as f32) as u32,
        traversal_cost: arg(4, d.traversal_cost),
        bins: arg(5, d.bins as f32) as u32,
        wide8: arg(6, 1.0) != 0.0,
        clustered_top: arg(7, 1.0) != 0.0,
    };
    let builds = arg(1, 5.0) as usize;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(arg(2, 2.0) as usize)
        .build()
        .expect("thread pool");
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    let mut nodes = 0;
    let mut hash = 0u64;
    let mut sah = 0.0;
    for b in 0..builds {
        let (t0, c0) = (Instant::now(), cpu_seconds());
        let bvh = pool.install(|| Bvh::build(&boxes, &opts));
        wall.push(t0.elapsed().as_secs_f64());
        cpu.push(cpu_seconds() - c0);
        nodes = bvh.node_count();
        if b == 0 {
            // Hash of the whole tree (nodes, order, bounds), to check that a builder change
            // gives the same tree on real boxes.
            let mut h = HashWrite(std::collections::hash_map::DefaultHasher::new());
            std::fmt::write(&mut h, format_args!("{bvh:?}")).expect("hash");
            hash = h.0.finish();
            sah = sah8(&bvh, opts.traversal_cost as f64 * 1.75);
        }
        drop(bvh);
    }
    wall.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    println!(
        "{} boxes, {opts:?}: build wall median {:.4} s (min {:.4}), CPU median {:.3} s, {:.2} B/prim, SAH {sah:.2}, tree hash {hash:016x}",
        boxes.len(),
        wall[builds / 2],
        wall[0],
        cpu[builds / 2],
        nodes as f64 * 112.0 / boxes.len() as f64
    );
}
