//! Measures `.gtubes` load speed: `load()` of a file (memory-mapped, checked, CRC-verified,
//! converted and validated into a `TubeSet`), against reading the same bytes with
//! `std::fs::read` (the I/O floor), and splits the load into its parts.
//!
//!     cargo run --release -p gtubes-formats --example native_speed [-- --points N]
//!
//! Synthesises N points (default 5,000,000) of 100-point random-walk streamlines with one
//! per-point attribute, saves them as `.gtubes` in the system temp directory, then times
//! (best of several runs, file in the page cache) and deletes the file.

use std::path::Path;
use std::time::Instant;

use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

fn synth(n: usize) -> Loaded {
    let mut rng = gtubes_testkit::Rng::new(12111);
    let mut rnd = || rng.f() - 0.5;
    let mut p = [0.0f32; 3];
    let mut points = Vec::with_capacity(n);
    let mut parent = Vec::with_capacity(n);
    for i in 0..n {
        for v in &mut p {
            *v += rnd();
        }
        points.push(Sphere::new(Vec3::from(p), 0.05));
        parent.push(if i % 100 == 0 { -1 } else { i as i64 - 1 });
    }
    let tubes = TubeSet::new(points, &parent).expect("valid");
    let fa = (0..n).map(|i| (i % 97) as f32 / 97.0).collect();
    let mut l = Loaded {
        tubes,
        point_type: Vec::new(),
        warnings: Vec::new(),
        lines: Vec::new(),
        attributes: Vec::new(),
        radius_is_default: false,
    };
    l.lines = (0..n).step_by(100).map(|i| i as u32).collect();
    l.attributes.push(Attribute {
        name: "fa".into(),
        per: Per::Point,
        components: 1,
        values: fa,
    });
    l
}

fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut t = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps {
        let s = Instant::now();
        let r = f();
        t = t.min(s.elapsed().as_secs_f64());
        out = Some(r);
    }
    (t, out.expect("reps >= 1"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n = args
        .iter()
        .position(|a| a == "--points")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(5_000_000usize);
    let l = synth(n);
    let path =
        std::env::temp_dir().join(format!("gtubes-native-speed-{}.gtubes", std::process::id()));
    let (ts, _) = best(1, || gtubes_formats::save(&path, &l).expect("save"));
    let size = std::fs::metadata(&path).expect("written").len() as f64;
    let mb = size / 1e6;
    println!(
        "{n} points, {:.1} MB ({:.0} bytes/point); save {ts:.3} s ({:.0} MB/s)",
        mb,
        size / n as f64,
        mb / ts
    );

    let reps = 7;
    let (tr, bytes) = best(reps, || std::fs::read(&path).expect("read"));
    println!(
        "std::fs::read          {:8.1} ms  {:6.0} MB/s  (I/O floor, page cache)",
        tr * 1e3,
        mb / tr
    );
    let (tl, loaded) = best(reps, || gtubes_formats::load(&path).expect("load"));
    assert_eq!(loaded.tubes.points(), l.tubes.points());
    println!(
        "load (mmap, whole)     {:8.1} ms  {:6.0} MB/s",
        tl * 1e3,
        mb / tl
    );
    let (tp, _) = best(reps, || {
        gtubes_formats::parse_native("x", &bytes).expect("parse")
    });
    println!(
        "parse_native(bytes)    {:8.1} ms  {:6.0} MB/s  (bytes already in memory)",
        tp * 1e3,
        mb / tp
    );

    // Parts of the load, on the in-memory bytes.
    let (tc, _) = best(reps, || crc32fast::hash(&bytes));
    println!(
        "  CRC-32 of the file   {:8.1} ms  {:6.0} MB/s",
        tc * 1e3,
        mb / tc
    );
    let parent: Vec<i64> = l
        .tubes
        .parent()
        .iter()
        .map(|&p| if p == u32::MAX { -1 } else { p as i64 })
        .collect();
    let (tv, _) = best(reps, || {
        TubeSet::new(l.tubes.points().to_vec(), &parent).expect("valid")
    });
    let (tclone, _) = best(reps, || l.tubes.points().to_vec());
    println!(
        "  TubeSet::new         {:8.1} ms  (incl. {:.1} ms to clone its input spheres)",
        tv * 1e3,
        tclone * 1e3
    );
    let _ = std::fs::remove_file(Path::new(&path));
}
