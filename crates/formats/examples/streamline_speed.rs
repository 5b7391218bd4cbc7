//! Measures streamline parse speed (one core; the parsers are single-threaded), whole parse
//! from bytes in memory to a validated `Loaded`.
//!
//!     cargo run --release -p gtubes-formats --example streamline_speed [-- FILE...] [--points N]
//!
//! Without files it synthesises N points (default 5,000,000) of 100-point random-walk
//! streamlines, writes them as a Float32LE `.tck` and as an ASCII legacy VTK (4 decimals), and
//! times both; then the large real files of `shared/data` when they exist.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

fn walk(n: usize) -> Vec<[f32; 3]> {
    let mut rng = gtubes_testkit::Rng::new(12111);
    let mut rnd = || rng.f() - 0.5;
    let mut p = [0.0f32; 3];
    (0..n)
        .map(|_| {
            for v in &mut p {
                *v += rnd();
            }
            p
        })
        .collect()
}

const LEN: usize = 100;

fn synth_tck(pts: &[[f32; 3]]) -> Vec<u8> {
    let mut out = b"mrtrix tracks\ndatatype: Float32LE\nfile: . 64\nEND\n".to_vec();
    out.resize(64, b' ');
    let nan = [f32::NAN; 3];
    for line in pts.chunks(LEN) {
        for p in line.iter().chain([&nan]) {
            for v in p {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    for _ in 0..3 {
        out.extend_from_slice(&f32::INFINITY.to_le_bytes());
    }
    out
}

fn synth_vtk(pts: &[[f32; 3]]) -> Vec<u8> {
    let mut s = String::with_capacity(pts.len() * 40);
    let _ = write!(
        s,
        "# vtk DataFile Version 3.0\nsynthetic\nASCII\nDATASET POLYDATA\nPOINTS {} float\n",
        pts.len()
    );
    for p in pts {
        let _ = writeln!(s, "{:.4} {:.4} {:.4}", p[0], p[1], p[2]);
    }
    let lines = pts.len().div_ceil(LEN);
    let _ = writeln!(s, "LINES {lines} {}", lines + pts.len());
    for (k, line) in pts.chunks(LEN).enumerate() {
        let _ = write!(s, "{}", line.len());
        for i in 0..line.len() {
            let _ = write!(s, " {}", k * LEN + i);
        }
        s.push('\n');
    }
    s.into_bytes()
}

fn time(name: &str, bytes: &[u8]) {
    let mb = bytes.len() as f64 / 1e6;
    let reps = (300.0 / mb).clamp(3.0, 500.0) as usize;
    let mut best = f64::INFINITY;
    let mut points = 0;
    let parse: fn(&str, &[u8]) -> Result<gtubes_formats::Loaded, gtubes_formats::FormatError> =
        match name.rsplit('.').next() {
            Some("tck") => gtubes_formats::parse_tck,
            Some("trk") => gtubes_formats::parse_trk,
            Some("trx") => gtubes_formats::parse_trx,
            _ => gtubes_formats::parse_vtk,
        };
    for _ in 0..reps {
        let t = Instant::now();
        let loaded = parse(name, bytes).unwrap_or_else(|e| panic!("{e}"));
        best = best.min(t.elapsed().as_secs_f64());
        points = loaded.tubes.len();
    }
    println!(
        "{name}: {mb:.1} MB, {points} points: best of {reps} {:.1} ms = {:.0} MB/s, {:.1} M points/s",
        best * 1e3,
        mb / best,
        points as f64 / best / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n = args
        .iter()
        .position(|a| a == "--points")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(5_000_000);
    let files: Vec<&String> = args.iter().filter(|a| a.contains('.')).collect();
    if !files.is_empty() {
        for f in files {
            time(f, &std::fs::read(f).expect("cannot read the file"));
        }
        return;
    }
    let pts = walk(n);
    time(&format!("synthetic-{n}.tck"), &synth_tck(&pts));
    time(&format!("synthetic-{n}-ascii.vtk"), &synth_vtk(&pts));
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    for f in [
        "tck/mrtrix_test_data_SIFT_phantom_tracks.tck",
        "vtk/wma_brain_0001.vtk",
        "trk/dipy_tracks300.trk",
        "trx/derived_trxpy_dipy_tracks300.trx",
    ] {
        if let Ok(b) = std::fs::read(shared.join(f)) {
            time(f, &b);
        }
    }
}
