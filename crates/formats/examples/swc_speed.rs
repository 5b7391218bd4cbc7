//! Measures SWC parse speed (one core; the parser is single-threaded).
//!
//!     cargo run --release -p gtubes-formats --example swc_speed [-- FILE.swc] [-- --points N]
//!
//! Without a file it synthesises an SWC of N points (default 5,000,000) shaped like real
//! reconstructions: random-walk branches, 3-4 decimals, ids 1..N in order.

use std::time::Instant;

fn synth(n: usize) -> Vec<u8> {
    use std::fmt::Write;
    let mut s = String::with_capacity(n * 48);
    s.push_str("# id type x y z radius parent\n");
    let mut rng = gtubes_testkit::Rng::new(12111);
    let mut rnd = || rng.f64() - 0.5;
    let (mut px, mut py, mut pz) = (0.0f64, 0.0f64, 0.0f64);
    for i in 1..=n {
        let parent = if i == 1 {
            -1
        } else if i % 97 == 0 {
            (i as i64) / 2
        } else {
            i as i64 - 1
        };
        px += rnd() * 2.0;
        py += rnd() * 2.0;
        pz += rnd() * 2.0;
        let r = 0.1 + (rnd() + 0.5) * 2.0;
        let _ = writeln!(s, "{i} 3 {px:.4} {py:.4} {pz:.3} {r:.4} {parent}");
    }
    s.into_bytes()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let points = args
        .iter()
        .position(|a| a == "--points")
        .and_then(|i| args.get(i + 1)?.parse().ok());
    let file = args.iter().find(|a| a.ends_with(".swc"));
    let (name, bytes) = match file {
        Some(f) => (f.clone(), std::fs::read(f).expect("cannot read the file")),
        None => {
            let n = points.unwrap_or(5_000_000);
            (format!("synthetic {n}-point SWC"), synth(n))
        }
    };
    let mb = bytes.len() as f64 / 1e6;
    // Enough repetitions for about 2 s of work; report the best (least disturbed) run.
    let reps = (200.0 / mb).clamp(3.0, 2000.0) as usize;
    let mut best = f64::INFINITY;
    let mut points = 0;
    for _ in 0..reps {
        let t = Instant::now();
        let loaded = gtubes_formats::parse_swc(&name, &bytes).expect("parse failed");
        best = best.min(t.elapsed().as_secs_f64());
        points = loaded.tubes.len();
    }
    println!(
        "{name}: {mb:.1} MB, {points} points, best of {reps}: {:.3} s = {:.0} MB/s",
        best,
        mb / best
    );
}
