//! Prints a hash of the whole built tree (nodes, order, bounds: the `Debug` output) for
//! streamline-like boxes, so two versions of the builder can be checked to give the same tree:
//! `cargo run --release -p gtubes-bvh --example tree_hash [-- walks steps threads]`.
//! Every 97th box is empty, and a few boxes repeat, so degenerate paths are covered too.

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_math::{Aabb, Vec3};
use std::hash::Hasher;

/// `fmt::Write` into a hasher: hashes `Debug` output without building the string.
struct HashWrite(std::collections::hash_map::DefaultHasher);
impl std::fmt::Write for HashWrite {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.write(s.as_bytes());
        Ok(())
    }
}

fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|s| s.parse().ok())
        .collect();
    let (walks, steps, threads) = (
        *a.first().unwrap_or(&2000),
        *a.get(1).unwrap_or(&100),
        *a.get(2).unwrap_or(&2),
    );
    let mut rng = gtubes_testkit::Rng::new(1);
    let mut f = || rng.signed();
    let mut boxes = Vec::with_capacity(walks * steps);
    for _ in 0..walks {
        let mut p = Vec3::new(f(), f(), f());
        for _ in 0..steps {
            let q = p + 0.01 * Vec3::new(f(), f(), f());
            let k = boxes.len();
            boxes.push(if k % 97 == 0 {
                Aabb::EMPTY
            } else if k % 1000 == 1 {
                boxes[k - 1]
            } else {
                Aabb::new(p.min(q) - Vec3::splat(0.002), p.max(q) + Vec3::splat(0.002))
            });
            p = q;
        }
    }
    for wide8 in [true, false] {
        let opts = BuildOptions {
            wide8,
            ..BuildOptions::default()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let bvh = pool.install(|| Bvh::build(&boxes, &opts));
        let mut h = HashWrite(Default::default());
        std::fmt::write(&mut h, format_args!("{bvh:?}")).unwrap();
        println!(
            "{} boxes, wide8 {wide8}, {threads} threads: tree hash {:016x}",
            boxes.len(),
            h.0.finish()
        );
    }
}
