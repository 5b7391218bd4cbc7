//! Work per primary ray on a scene file: leaves visited and link tests, with the fitted camera.
//! `cargo run --release -p gtubes-scene --example leaf_stats -- SCENE.tubes [W [CLUSTERED]]`
//! (`CLUSTERED` 0 builds the BVH without the clustered top, `BuildOptions::clustered_top`)
//! (reads the peer `.tubes` format directly so it needs no formats crate).

use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_scene::Scene;
use gtubes_tubes::TubeSet;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let bytes = std::fs::read(&args[1]).expect("read scene");
    let w: u32 = args.get(2).map_or(512, |s| s.parse().unwrap());
    let n = u64::from_le_bytes(bytes[8..16].try_into().unwrap()) as usize;
    let (mut pts, mut parent) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let r = &bytes[16 + 20 * i..36 + 20 * i];
        let f = |k: usize| f32::from_le_bytes(r[4 * k..4 * k + 4].try_into().unwrap());
        pts.push(Sphere::new(Vec3::new(f(0), f(1), f(2)), f(3)));
        parent.push(i32::from_le_bytes(r[16..20].try_into().unwrap()) as i64);
    }
    let set = TubeSet::new(pts, &parent).expect("valid");
    let mut opts = gtubes_scene::SceneOptions::default();
    opts.bvh.clustered_top = args.get(3).is_none_or(|s| s != "0");
    let t0 = std::time::Instant::now();
    let scene = Scene::build_with(&set, &opts);
    println!(
        "clustered_top {}: scene build {:.3} s wall",
        opts.bvh.clustered_top,
        t0.elapsed().as_secs_f64()
    );
    let b = scene.bounds();
    let c = b.center();
    let radius = b.extent().length() * 0.5;
    let half = 20f32.to_radians();
    let eye = c + Vec3::Z * (radius / half.sin());
    let (mut leaves, mut tests, mut hits) = (0u64, 0u64, 0u64);
    for y in 0..w {
        for x in 0..w {
            let u = (x as f32 + 0.5) / w as f32 * 2.0 - 1.0;
            let v = 1.0 - (y as f32 + 0.5) / w as f32 * 2.0;
            let d = Vec3::new(u * half.tan(), v * half.tan(), -1.0);
            let ray = Ray::new(eye, d);
            let (l, t, h) = scene.count_work(&ray);
            leaves += l as u64;
            tests += t as u64;
            hits += h as u64;
        }
    }
    let rays = (w * w) as f64;
    println!(
        "rays {rays}  hit {:.1}%  leaves/ray {:.2}  link tests/ray {:.2}  bytes/link {:.2}",
        100.0 * hits as f64 / rays,
        leaves as f64 / rays,
        tests as f64 / rays,
        scene.memory().bytes_per_link()
    );
}
