//! Two prebuilt scenes timed frame by frame in one process, alternated (A, B, B, A, A, B, ...),
//! for A/B comparisons of layouts or builds of one input that separate runs cannot resolve on
//! a shared machine: there the CPU time of a whole run swings by 10–30% with what the rest of
//! the machine does, while two frames a quarter second apart see nearly the same machine.
//!
//! ```text
//! cargo run --release --example frames_ab -- A.gtscene B.gtscene [--pairs N]
//!     [--size WxH] [--camera-pos X,Y,Z --camera-target X,Y,Z] [--fovy DEG]
//! ```
//!
//! Ray caster, one sample per pixel, colour and depth filled (what `gtubes bench` times), the
//! rayon pool's default threads. The camera is the one `gtubes bench A` makes with the same
//! options (A's fitted view when no pose is given). Prints, as one JSON line, the CPU seconds (getrusage, all threads)
//! of each frame of each scene, their medians, the median and quartiles of the per-pair
//! ratios B / A, and both scenes' hits (the same camera, so equal for the same geometry).

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use gtubes_render::{Aovs, Buffers, Camera, RenderSettings, Traceable};
use gtubes_request::layout::TubeScene;

/// `gtubes bench`'s CPU clock (the binary's module, not a library's: included by path).
#[allow(dead_code)]
#[path = "../crates/cli/rusage.rs"]
mod rusage;
use rusage::cpu_seconds;

fn vec3(s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{s:?}: expected X,Y,Z"))?;
    match v[..] {
        [x, y, z] => Ok([x, y, z]),
        _ => bail!("{s:?}: expected three numbers X,Y,Z"),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// CPU and wall seconds of one frame of `scene`, and its hits.
fn frame<S: Traceable>(scene: &S, cam: &Camera, buffers: &mut Buffers) -> (f64, f64, usize) {
    let settings = RenderSettings::default();
    let (c0, t0) = (cpu_seconds(), Instant::now());
    let hits = gtubes_render::render_into(scene, cam, &settings, buffers, |_, _| {}).hits();
    (cpu_seconds() - c0, t0.elapsed().as_secs_f64(), hits)
}

fn frame_of(s: &TubeScene, cam: &Camera, buffers: &mut Buffers) -> (f64, f64, usize) {
    match s {
        TubeScene::F32(s) => frame(s, cam, buffers),
        TubeScene::Compact(s) => frame(s, cam, buffers),
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut files, mut pairs, mut size, mut fovy) =
        (Vec::new(), 10usize, (1024u32, 1024u32), None);
    let (mut eye, mut target) = (None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--pairs" => pairs = value()?.parse().context("--pairs")?,
            "--fovy" => fovy = Some(value()?.parse().context("--fovy")?),
            "--camera-pos" => eye = Some(vec3(value()?)?),
            "--camera-target" => target = Some(vec3(value()?)?),
            "--size" => {
                let v = value()?;
                let (w, h) = v
                    .split_once('x')
                    .with_context(|| format!("--size {v}: WxH"))?;
                size = (w.parse().context("--size")?, h.parse().context("--size")?);
            }
            f if !f.starts_with("--") => files.push(f.to_string()),
            f => bail!("unknown option {f}"),
        }
    }
    let [a, b] = &files[..] else {
        bail!("usage: frames_ab A.gtscene B.gtscene [--pairs N] [--size WxH] [--camera-pos X,Y,Z --camera-target X,Y,Z] [--fovy DEG]");
    };
    if pairs == 0 {
        bail!("--pairs must be at least 1");
    }
    let open = |f: &str| {
        gtubes_request::prebuilt::open(Path::new(f)).with_context(|| format!("opening {f}"))
    };
    let (pa, pb) = (open(a)?, open(b)?);
    // The camera `gtubes bench A` would use with the same options.
    let defaults = gtubes_request::CameraRequest::default();
    let cam = gtubes_request::CameraRequest {
        size,
        pos: eye,
        target,
        fovy: fovy.unwrap_or(defaults.fovy),
        ..defaults
    }
    .camera_from(pa.scene.bounds(), &pa.outline, pa.centroid)?;
    let mut buffers = Buffers::with_aovs(Aovs::DEPTH);
    // A first frame of each: pages mapped, caches warm; their hits reported.
    let hits = [
        frame_of(&pa.scene, &cam, &mut buffers).2,
        frame_of(&pb.scene, &cam, &mut buffers).2,
    ];
    let (mut ca, mut cb, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let (mut wa, mut wb) = (Vec::new(), Vec::new());
    for p in 0..pairs {
        let order: [&TubeScene; 2] = if p % 2 == 0 {
            [&pa.scene, &pb.scene]
        } else {
            [&pb.scene, &pa.scene]
        };
        let r0 = frame_of(order[0], &cam, &mut buffers);
        let r1 = frame_of(order[1], &cam, &mut buffers);
        let (ra, rb) = if p % 2 == 0 { (r0, r1) } else { (r1, r0) };
        ca.push(ra.0);
        cb.push(rb.0);
        wa.push(ra.1);
        wb.push(rb.1);
        ratios.push(rb.0 / ra.0);
    }
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let q = |f: f64| sorted[((sorted.len() - 1) as f64 * f).round() as usize];
    let out = serde_json::json!({
        "a": a, "b": b, "pairs": pairs, "size": [size.0, size.1],
        "threads": rayon::current_num_threads(),
        "cpu_a": ca.clone(), "cpu_b": cb.clone(),
        "cpu_a_median": median(&mut ca), "cpu_b_median": median(&mut cb),
        "wall_a_median": median(&mut wa), "wall_b_median": median(&mut wb),
        "ratio_median": q(0.5), "ratio_q1": q(0.25), "ratio_q3": q(0.75),
        "hits": hits,
    });
    println!("{out}");
    Ok(())
}
