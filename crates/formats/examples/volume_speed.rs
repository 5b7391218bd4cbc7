//! Measures volume load and trilinear sampling speed (one core).
//!
//!     cargo run --release -p gtubes-formats --example volume_speed [-- FILE.nii.gz]
//!
//! Without a file it synthesises an MNI-template-sized volume (197 x 233 x 189 u8, 8.7 MB) as
//! a NIfTI-1 file, plain and gzip-compressed, with smooth contents plus noise (gzip keeps
//! about 3/4 of it). Prints the median of 5 loads and the samples per second
//! of `Volume::sample_trilinear` at random points inside the box.

use std::io::Write;
use std::time::Instant;

fn synth() -> Vec<u8> {
    let (nx, ny, nz) = (197usize, 233usize, 189usize);
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3i16, nx as i16, ny as i16, nz as i16, 1, 1, 1, 1]
        .iter()
        .enumerate()
    {
        h[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&2i16.to_le_bytes());
    h[72..74].copy_from_slice(&8i16.to_le_bytes());
    for i in 0..4 {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&352f32.to_le_bytes());
    h[254..256].copy_from_slice(&1i16.to_le_bytes());
    let srow = [
        [1f32, 0., 0., -98.],
        [0., 1., 0., -134.],
        [0., 0., 1., -72.],
    ];
    for (r, row) in srow.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            let at = 280 + 16 * r + 4 * c;
            h[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    let mut rng = gtubes_testkit::Rng::new(7);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let (x, y, z) = (i as f64 / 20.0, j as f64 / 25.0, k as f64 / 18.0);
                let v = 120.0 + 60.0 * (x.sin() * y.cos() + (z * 1.3).sin()) + 8.0 * rng.f64();
                h.push(v.clamp(0.0, 255.0) as u8);
            }
        }
    }
    h
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_load(name: &str, bytes: &[u8], out_mb: f64) -> gtubes_volume::Volume {
    let mut times = Vec::new();
    let mut vol = None;
    for _ in 0..5 {
        let t = Instant::now();
        let l = gtubes_formats::parse_volume(name, bytes, None).unwrap();
        times.push(t.elapsed().as_secs_f64());
        vol = Some(l.volume);
    }
    let s = median(times);
    println!(
        "{name:<14} {:>7.2} MB in  {:>7.4} s  {:>7.0} MB/s of voxels",
        bytes.len() as f64 / 1e6,
        s,
        out_mb / s
    );
    vol.unwrap()
}

fn main() {
    let arg = std::env::args().nth(1);
    let plain = match &arg {
        Some(p) => std::fs::read(p).unwrap(),
        None => synth(),
    };
    let probe = gtubes_formats::parse_volume("probe", &plain, None).unwrap();
    let out_mb = probe.volume.voxel_bytes() as f64 / 1e6;
    println!(
        "volume {:?} {} ({out_mb:.1} MB of voxels)",
        probe.volume.dims(),
        probe.volume.voxels().type_name()
    );
    let vol = if arg.is_some() {
        time_load("file", &plain, out_mb)
    } else {
        time_load("plain .nii", &plain, out_mb);
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&plain).unwrap();
        let gz = e.finish().unwrap();
        time_load(".nii.gz", &gz, out_mb)
    };
    let d = vol.dims();
    let mut rng = gtubes_testkit::Rng::new(3);
    let random: Vec<[f64; 3]> = (0..4_000_000)
        .map(|_| [0, 1, 2].map(|a| rng.f64() * d[a] as f64 - 0.5))
        .collect();
    // Rays through the volume in 0.5-voxel steps (a volume march's access pattern).
    let mut rays = Vec::with_capacity(4_000_000);
    while rays.len() < 4_000_000 {
        let o = [0, 1, 2].map(|a| rng.f64() * d[a] as f64 - 0.5);
        let dir = {
            let v = rng.unit();
            [v.x as f64, v.y as f64, v.z as f64]
        };
        for s in 0..400 {
            let p = [0, 1, 2].map(|a| o[a] + dir[a] * 0.5 * s as f64);
            if !vol.contains_index(p) {
                break;
            }
            rays.push(p);
        }
    }
    for (what, pts) in [("random points", &random), ("along rays", &rays)] {
        let mut times = Vec::new();
        let mut sum = 0.0;
        for _ in 0..5 {
            let t = Instant::now();
            sum += pts
                .iter()
                .map(|&p| vol.sample_trilinear(p).unwrap_or(0.0))
                .sum::<f64>();
            times.push(t.elapsed().as_secs_f64());
        }
        let s = median(times);
        println!(
            "trilinear      {:>6.1} M samples/s, {what} (one core; checksum {sum:.0})",
            pts.len() as f64 / s / 1e6
        );
    }
}
