//! `gtubes bench`: a benchmark, never a test. Reports medians, and CPU seconds beside wall time
//! because the shared machines give a process anywhere from a third of a core to all of them.

use anyhow::Result;
use serde_json::json;
use std::time::Instant;

use gtubes_request::{Loaded, Overrides, Request};

use crate::flags::BenchArgs;
use crate::{job, rusage};

pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// What one benchmark measured.
struct Report {
    mem: gtubes_variants::Memory,
    build_s: f64,
    build_cpu: f64,
    hits: usize,
    frame_s: f64,
    cpu_s: f64,
    /// `(voxel bytes, acceleration bytes)` of the volume, when there is one.
    volume: Option<(usize, usize)>,
    /// Colours, opacities and material ids (not in bytes per link).
    attributes: usize,
    /// The compact layout's snap and counts, when the scene was built compact.
    compact: Option<(gtubes_scene::SnapReport, gtubes_scene::CompactStats)>,
}

/// Median wall and CPU seconds of `frames` calls of `frame`.
fn time_frames(frames: usize, mut frame: impl FnMut()) -> (f64, f64) {
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    for _ in 0..frames {
        let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
        frame();
        wall.push(t0.elapsed().as_secs_f64());
        cpu.push(rusage::cpu_seconds() - c0);
    }
    (median(&mut wall), median(&mut cpu))
}

/// What bench times: loaded tubes (built in the timing) or a prebuilt scene (mapped).
enum Input<'a> {
    Tubes(&'a Loaded),
    Prebuilt(Box<gtubes_request::prebuilt::Prebuilt>),
}

/// The compact layout (`--layout compact`, or `auto` on a big input, or a compact prebuilt
/// scene) through the shipped renderer: the plain tube scene only.
fn bench_compact(a: &BenchArgs, req: &Request, input: Input) -> Result<Report> {
    if req.volume.is_some() || !req.context.is_empty() {
        anyhow::bail!(
            "the compact layout benches the plain tube scene: not with --volume, --mesh or --clip"
        );
    }
    let (scene, build_s, build_cpu, cam) = match input {
        Input::Tubes(input) => {
            let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
            let scene = gtubes_scene::CompactScene::build(&input.tubes)?;
            let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
            let bounds = gtubes_render::Traceable::bounds(&scene);
            let cam = req.camera.camera_with(&input.tubes, bounds, &[])?;
            (scene, build_s, build_cpu, cam)
        }
        // Mapped, not built: its load time is the whole of it.
        Input::Prebuilt(p) => {
            let p = *p;
            let gtubes_request::layout::TubeScene::Compact(scene) = p.scene else {
                unreachable!("bench_compact is given compact scenes")
            };
            let bounds = scene.bounds();
            let cam = req.camera.camera_from(bounds, &p.outline, p.centroid)?;
            (scene, 0.0, 0.0, cam)
        }
    };
    if a.camera.print_camera {
        eprintln!("{}", cam.to_args());
    }
    let settings = gtubes_render::RenderSettings {
        spp: 1,
        time_limit: None,
        background: [0.0; 3],
        ..req.settings(&cam)?
    };
    let m = scene.memory();
    let (hits, frame_s, cpu_s) = time_scene(a, &scene, &cam, &settings)?;
    Ok(Report {
        mem: gtubes_variants::Memory {
            geometry: m.geometry,
            bvh: m.bvh,
            links: m.links,
            primitives: scene.points(),
        },
        build_s,
        build_cpu,
        hits,
        frame_s,
        cpu_s,
        volume: None,
        attributes: m.attributes,
        compact: Some((scene.snap(), scene.stats())),
    })
}

/// The shipped scene through the shipped renderer (any `--renderer`).
fn bench_shipped(a: &BenchArgs, req: &Request, input: Input) -> Result<Report> {
    let (scene, build_s, build_cpu, tubes, prebuilt) = match input {
        Input::Tubes(input) => {
            let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
            let scene = gtubes_scene::Scene::build(&input.tubes); // no spinner inside a timing
            let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
            (scene, build_s, build_cpu, Some(&input.tubes), None)
        }
        // Mapped, not built: its load time is the whole of it.
        Input::Prebuilt(p) => {
            let p = *p;
            let gtubes_request::layout::TubeScene::F32(scene) = p.scene else {
                unreachable!("bench_shipped is given f32 scenes")
            };
            (scene, 0.0, 0.0, None, Some((p.outline, p.centroid)))
        }
    };
    // Context meshes (`--mesh`) are loaded and built outside the timed build.
    let meshes = req.context.load_meshes(&gtubes_request::Quiet)?;
    let bounds = scene
        .bounds()
        .union(&gtubes_request::context::mesh_bounds(&meshes));
    let mut outline = gtubes_request::context::mesh_outline(&meshes);
    let cam = match (tubes, prebuilt) {
        (Some(tubes), _) => req.camera.camera_with(tubes, bounds, &outline)?,
        (None, Some((tube_outline, centroid))) => {
            outline.extend(tube_outline);
            req.camera.camera_from(bounds, &outline, centroid)?
        }
        (None, None) => unreachable!("a scene comes from tubes or a prebuilt file"),
    };
    if a.camera.print_camera {
        // stderr: stdout is the report (one JSON object with --json).
        eprintln!("{}", cam.to_args());
    }
    // One sample per pixel per frame, as the paper's frames per second count them; each
    // timed frame is sample index 0 of its own render (deterministic, same work).
    let mut settings = gtubes_render::RenderSettings {
        spp: 1,
        time_limit: None,
        background: [0.0; 3],
        ..req.settings(&cam)?
    };
    let mem = gtubes_variants::Tracer::memory(&scene);
    let attributes = scene.memory().attributes;
    let mut volume_bytes = None;
    let (hits, frame_s, cpu_s) = match (&req.volume, req.context.is_empty()) {
        (None, true) => time_scene(a, &scene, &cam, &settings)?,
        (volume, empty) => {
            let volume = match volume {
                Some(v) => Some(v.load(&gtubes_request::Quiet)?),
                None => None,
            };
            volume_bytes = volume.as_ref().map(|v| {
                (
                    v.medium.volume().voxel_bytes(),
                    v.medium.acceleration_bytes(),
                )
            });
            if empty {
                let scene = job::with_volume(scene, volume.expect("a volume"), &mut settings);
                time_scene(a, &scene, &cam, &settings)?
            } else {
                settings.materials = req.context.materials(
                    std::mem::take(&mut settings.materials),
                    scene.material_count(),
                    req.render.material,
                );
                let world = req.context.world(scene, meshes)?;
                match volume {
                    Some(v) => {
                        let scene = job::world_with_volume(world, v, &mut settings);
                        time_scene(a, &scene, &cam, &settings)?
                    }
                    None => time_scene(a, &world, &cam, &settings)?,
                }
            }
        }
    };
    Ok(Report {
        mem,
        build_s,
        build_cpu,
        hits,
        frame_s,
        cpu_s,
        volume: volume_bytes,
        attributes,
        compact: None,
    })
}

/// Hits of a first frame, then the median wall and CPU seconds of `--frames` frames of `scene`.
fn time_scene<S: gtubes_render::Traceable>(
    a: &BenchArgs,
    scene: &S,
    cam: &gtubes_render::Camera,
    settings: &gtubes_render::RenderSettings,
) -> Result<(usize, f64, f64)> {
    settings.check(scene)?;
    // Frames reuse one set of buffers, as an interactive loop would: fresh 80 MB buffers
    // per frame would time the kernel's page faults, not the renderer. The colour and the
    // depth (the hits) are filled, what the peers' harnesses write.
    let mut buffers = gtubes_render::Buffers::with_aovs(gtubes_render::Aovs::DEPTH);
    let hits = gtubes_render::render_into(scene, cam, settings, &mut buffers, |_, _| {}).hits();
    let (frame_s, cpu_s) = time_frames(a.frames, || {
        let f = gtubes_render::render_into(scene, cam, settings, &mut buffers, |_, _| {});
        std::hint::black_box(f);
    });
    Ok((hits, frame_s, cpu_s))
}

/// A Table 1 variant through the shipped renderers (any `--renderer`, reused buffers), the
/// renderer monomorphised for the variant.
fn bench_variant(
    a: &BenchArgs,
    req: &Request,
    input: &Loaded,
    v: gtubes_variants::Variant,
) -> Result<Report> {
    let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
    let scene = gtubes_variants::VariantScene::build(&input.tubes, v)?;
    let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
    let cam = req.camera.camera(&input.tubes, scene.bounds())?;
    if a.camera.print_camera {
        eprintln!("{}", cam.to_args());
    }
    let settings = gtubes_render::RenderSettings {
        spp: 1,
        time_limit: None,
        background: [0.0; 3],
        ..req.settings(&cam)?
    };
    scene.check(&settings)?;
    let mut buffers = gtubes_render::Buffers::with_aovs(gtubes_render::Aovs::DEPTH);
    let hits = scene.render_into(&cam, &settings, &mut buffers).hits();
    let (frame_s, cpu_s) = time_frames(a.frames, || {
        std::hint::black_box(scene.render_into(&cam, &settings, &mut buffers));
    });
    Ok(Report {
        mem: scene.memory(),
        build_s,
        build_cpu,
        hits,
        frame_s,
        cpu_s,
        volume: None,
        attributes: 0,
        compact: None,
    })
}

/// The timing lines of the text report, shared with `bench --tessellate` so both read the same.
pub(crate) fn print_timing(
    frame_s: f64,
    cpu_s: f64,
    threads: usize,
    (w, h): (u32, u32),
    hits: usize,
) {
    let rays = w as f64 * h as f64;
    let mrays = rays / frame_s * 1e-6;
    let mrays_cpu = rays / (cpu_s / threads as f64) * 1e-6;
    println!(
        "frame_s      {frame_s:.5}   (median wall; {:.2} frames/s)",
        1.0 / frame_s
    );
    println!("cpu_s        {cpu_s:.5}   (median CPU seconds per frame, all threads)");
    println!("Mrays_s      {mrays:.3}   (wall clock)");
    println!("Mrays_cpu    {mrays_cpu:.3}   (rays / (cpu_s / threads))");
    println!(
        "hits         {hits} / {} ({:.2}%)",
        w * h,
        100.0 * hits as f64 / rays
    );
}

pub fn run(a: &BenchArgs) -> Result<()> {
    // Under MPI every rank runs all of this; rank 0 alone prints the report (crate::dist).
    let dist = crate::dist::Dist::start(a.mpi_mode, a.mpi_composite)?;
    let r = run_on(a, dist.as_ref());
    crate::dist::Dist::finish(dist.as_ref(), r)
}

fn run_on(a: &BenchArgs, dist: Option<&crate::dist::Dist>) -> Result<()> {
    if a.frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    let ex = crate::request::given(&a.input, &a.explicit);
    let mut o = Overrides {
        volume: a.volume.overrides(),
        layout: a.layout,
        ..Overrides::default()
    };
    crate::request::camera(&a.camera, &ex, &mut o);
    crate::request::shading(&a.shading, &ex, &mut o);
    crate::request::context(&a.context, &ex, &mut o);
    o.style = crate::request::style(&a.style, &ex);
    // bench times the paper's cameras and renderer: the peers' fit (the peer programs compare
    // with it pixel by pixel) and the ray caster unless flags (or a scene file) say otherwise.
    if !gtubes_request::is_scene(&a.input) {
        o.camera_preset = o
            .camera_preset
            .or(Some(gtubes_request::CameraPreset::Peers));
        o.renderer = o.renderer.or(Some(gtubes_request::Renderer::Raycast));
    }
    if !a.tessellate {
        if let Some(id) = crate::flags::MeshQualityArgs::IDS
            .iter()
            .find(|id| a.explicit.has(id))
        {
            anyhow::bail!("--{} needs --tessellate", id.replace('_', "-"));
        }
    }
    // Each timed frame is one sample per pixel (the paper's frames per second).
    for flag in ["spp", "time_limit"] {
        if a.explicit.has(flag) {
            anyhow::bail!(
                "--{} is for gtubes render: bench times frames of one sample per pixel \
                 (see --frames)",
                flag.replace('_', "-")
            );
        }
    }
    let req = crate::request::open(&a.input, &o)?;
    gtubes_request::check_used(req.render.renderer, |f| a.explicit.has(f))?;
    if req.render.min_pixel_width > 0.0 {
        anyhow::bail!(
            "--min-pixel-width changes the geometry for an image: use it with render or view"
        );
    }
    #[cfg(feature = "mpi")]
    if let Some(d) = dist.filter(|d| d.is_data()) {
        if gtubes_request::prebuilt::is_prebuilt(&a.input) {
            if a.tessellate || a.variant.is_some() {
                anyhow::bail!(
                    "under MPI, bench times the shipped tube scene: no --tessellate or --variant"
                );
            }
            let threads = a.threads.unwrap_or_else(rayon::current_num_threads);
            return crate::cmd::bench_mpi::run_file(d, a, &req, threads);
        }
        if !a.tessellate && a.variant.is_none() {
            if let Some(ix) = job::open_native_index(&req)? {
                let threads = a.threads.unwrap_or_else(rayon::current_num_threads);
                return crate::cmd::bench_mpi::run_index(d, a, &req, &ix, threads);
            }
        }
    }
    let t0 = Instant::now();
    let mut prebuilt = job::open_prebuilt(&req, &a.input, a.layout)?;
    let input = match prebuilt {
        Some(_) => {
            if a.tessellate || a.variant.is_some() {
                anyhow::bail!(
                    "{}: a prebuilt scene benches the shipped tube scene only (no --tessellate, \
                     --variant)",
                    a.input
                );
            }
            // The scene holds the tubes; this tube set stays empty.
            Loaded {
                tubes: gtubes_request::TubeSet::default(),
                load_s: t0.elapsed().as_secs_f64(),
            }
        }
        None => req.load(&job::Stderr)?,
    };
    let points = match &prebuilt {
        Some(p) => p.scene.points(),
        None => input.tubes.len(),
    };
    let threads = a.threads.unwrap_or_else(rayon::current_num_threads);
    if req.volume.is_some() && (a.tessellate || a.variant.is_some()) {
        anyhow::bail!(
            "--volume is benchmarked with the shipped tube scene only (no --tessellate, --variant)"
        );
    }
    if a.tessellate && a.variant.is_some() {
        anyhow::bail!("--tessellate and --variant are different benchmarks: give one of them");
    }
    if !req.context.is_empty() && (a.tessellate || a.variant.is_some()) {
        anyhow::bail!(
            "--mesh and --clip bench the shipped tube scene: not with --tessellate or --variant"
        );
    }
    if let Some(d) = dist {
        if a.tessellate || a.variant.is_some() {
            anyhow::bail!(
                "under MPI, bench times the shipped tube scene: no --tessellate or --variant"
            );
        }
        if let Some(p) = prebuilt.take() {
            // Image mode: every rank maps the whole file, as one process does.
            return d.bench_prebuilt(a, &req, p, input.load_s, threads);
        }
        return d.bench(a, &req, &input, threads);
    }
    if a.tessellate {
        return crate::cmd::bench_mesh::run(a, &req, &input, threads);
    }
    let report = job::with_threads(Some(threads), || -> Result<_> {
        match a.variant {
            None => match prebuilt.take() {
                Some(p) if matches!(p.scene, gtubes_request::layout::TubeScene::Compact(_)) => {
                    bench_compact(a, &req, Input::Prebuilt(Box::new(p)))
                }
                Some(p) => bench_shipped(a, &req, Input::Prebuilt(Box::new(p))),
                None if req
                    .layout
                    .is_compact(&input.tubes, gtubes_request::layout::physical_memory()) =>
                {
                    bench_compact(a, &req, Input::Tubes(&input))
                }
                None => bench_shipped(a, &req, Input::Tubes(&input)),
            },
            Some(v) => bench_variant(a, &req, &input, v),
        }
    })??;
    let Report {
        mem,
        build_s,
        build_cpu,
        hits,
        frame_s,
        cpu_s,
        volume,
        attributes,
        compact,
    } = report;
    let layout = if compact.is_some() { "compact" } else { "f32" };
    let variant = a.variant.unwrap_or_default().name();
    // Every variant goes through the shipped renderers' loop (`Traceable`).
    let frame_loop = "render";
    let (w, h) = req.camera.size;
    let rays = w as f64 * h as f64;
    let mrays = rays / frame_s * 1e-6;
    let mrays_cpu = rays / (cpu_s / threads as f64) * 1e-6;
    let renderer = format!("{:?}", req.render.renderer).to_lowercase();
    if a.json {
        let mut v = json!({
            "harness": "gtubes", "renderer": renderer,
            "fps": 1.0 / frame_s, "input": a.input, "width": w, "height": h, "threads": threads,
            "points": points, "links": mem.links,
            "load_s": input.load_s, "build_s": build_s, "build_cpu_s": build_cpu,
            "frame_s": frame_s, "cpu_s": cpu_s, "mrays_per_s": mrays, "mrays_cpu": mrays_cpu,
            "hits": hits, "bytes_per_link": mem.bytes_per_link(),
            "geometry_bytes": mem.geometry, "bvh_bytes": mem.bvh,
            "variant": variant, "frame_loop": frame_loop, "bvh_primitives": mem.primitives,
            "peak_rss_bytes": rusage::peak_rss_bytes(),
            "volume_voxel_bytes": volume.map(|v| v.0),
            "volume_acceleration_bytes": volume.map(|v| v.1),
            "layout": layout, "attribute_bytes": attributes,
        });
        for (k, x) in gtubes_request::info::compact_json_or_null(compact) {
            v[k] = x;
        }
        println!("{v}");
    } else {
        println!(
            "input        {}  ({} points, {} links)",
            a.input, points, mem.links
        );
        println!(
            "image        {w}x{h}, {threads} threads, {} frames",
            a.frames
        );
        println!("variant      {variant}   (frame loop: {frame_loop})");
        println!("load_s       {:.4}", input.load_s);
        println!("build_s      {build_s:.4}   (cpu {build_cpu:.4} s)");
        println!("renderer     {renderer}");
        print_timing(frame_s, cpu_s, threads, (w, h), hits);
        println!(
            "bytes/link   {:.2}   (geometry {} + BVH {} bytes)",
            mem.bytes_per_link(),
            mem.geometry,
            mem.bvh
        );
        println!("primitives   {}   (BVH primitives)", mem.primitives);
        println!("layout       {layout}   (attributes {attributes} bytes, apart)");
        if let Some((s, c)) = compact {
            println!(
                "snap         {} nodes; {}",
                c.nodes,
                gtubes_request::info::compact_line(&s, &c)
            );
        }
        if let Some((voxels, accel)) = volume {
            println!(
                "volume       {voxels} bytes of voxels + {accel} bytes of min/max grid ({:.2}%)",
                100.0 * accel as f64 / voxels as f64
            );
        }
        println!(
            "peak_rss_MiB {:.1}",
            rusage::peak_rss_bytes() as f64 / (1 << 20) as f64
        );
    }
    Ok(())
}
