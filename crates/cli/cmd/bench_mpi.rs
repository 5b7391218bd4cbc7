//! `gtubes bench` as an MPI job: the shipped tube scene, image- or data-parallel. Each timed
//! frame starts at a barrier and ends when rank 0 has the whole image; every rank reports its
//! medians (wall, CPU, own render, compositing, bytes sent) and its memory, and rank 0 prints
//! them with the sums.

use anyhow::Result;
use serde_json::json;
use std::time::Instant;

use gtubes_render::{Buffers, Camera, RenderSettings, Traceable};
use gtubes_request::{Loaded, Request};

use crate::cmd::bench::median;
use crate::dist::{Dist, FileBrick};
use crate::flags::BenchArgs;
use crate::rusage;

/// Per-rank medians, in the order they travel.
const FIELDS: [&str; 10] = [
    "frame_s",
    "cpu_s",
    "render_s",
    "composite_s",
    "bytes_sent",
    "links",
    "scene_bytes",
    "peak_rss_bytes",
    "build_s",
    "touched_bytes",
];

pub fn run(d: &Dist, a: &BenchArgs, req: &Request, input: &Loaded, threads: usize) -> Result<()> {
    if req.volume.is_some() || !req.context.is_empty() {
        anyhow::bail!("under MPI, bench times the tube scene alone: no --volume, --mesh or --clip");
    }
    let (ranks, hits) = crate::job::with_threads(Some(threads), || -> Result<_> {
        let tubes = &input.tubes;
        let t0 = Instant::now();
        let settings_for = |cam: &Camera| -> Result<RenderSettings> {
            Ok(RenderSettings {
                spp: 1,
                time_limit: None,
                background: [0.0; 3],
                ..req.settings(cam)?
            })
        };
        let outline = gtubes_request::context::mesh_outline(&[]);
        if d.is_data() {
            // The settings need the camera, the camera the scene's bounds: the bricks know both.
            let bricks = gtubes_mpi::Bricks::split(tubes, d.cluster().size());
            let cam = req
                .camera
                .camera_with(tubes, bricks.scene_bounds(), &outline)?;
            let settings = settings_for(&cam)?;
            let brick = crate::dist::Brick::new(d.cluster(), tubes, &settings, &cam)?;
            let build_s = t0.elapsed().as_secs_f64();
            let scene = brick.clipped();
            let mem = brick.scene.memory();
            let bytes = (mem.geometry + mem.bvh + mem.attributes) as f64;
            settings.check(&scene)?;
            d.checkpoint()?;
            time(
                d,
                a,
                &scene,
                &cam,
                &settings,
                [mem.links as f64, bytes, build_s, 0.0],
            )
        } else {
            let scene = gtubes_scene::Scene::build(tubes);
            let build_s = t0.elapsed().as_secs_f64();
            let cam = req.camera.camera_with(tubes, scene.bounds(), &outline)?;
            let settings = settings_for(&cam)?;
            let mem = scene.memory();
            let bytes = (mem.geometry + mem.bvh + mem.attributes) as f64;
            settings.check(&scene)?;
            d.checkpoint()?;
            time(
                d,
                a,
                &scene,
                &cam,
                &settings,
                [mem.links as f64, bytes, build_s, 0.0],
            )
        }
    })??;
    let links = input
        .tubes
        .parent()
        .iter()
        .filter(|&&p| p != gtubes_tubes::NO_PARENT)
        .count();
    let whole = Whole {
        points: input.tubes.len(),
        links,
        load_s: input.load_s,
        file_bytes: None,
    };
    report(d, a, req, threads, &ranks, hits, &whole)
}

/// Image mode from a `.gtscene` of either layout: every rank maps the whole file (as one
/// process does; `load_s` is this rank's open) and renders its bands.
pub fn run_prebuilt(
    d: &Dist,
    a: &BenchArgs,
    req: &Request,
    p: gtubes_request::prebuilt::Prebuilt,
    load_s: f64,
    threads: usize,
) -> Result<()> {
    use gtubes_request::layout::TubeScene;
    if req.volume.is_some() || !req.context.is_empty() {
        anyhow::bail!("under MPI, bench times the tube scene alone: no --volume, --mesh or --clip");
    }
    debug_assert!(
        !d.is_data(),
        "data mode reads its part of the file (run_file)"
    );
    let (ranks, hits) = crate::job::with_threads(Some(threads), || -> Result<_> {
        let cam = crate::job::camera_prebuilt(req, &p, &[], None)?;
        let settings = RenderSettings {
            spp: 1,
            time_limit: None,
            background: [0.0; 3],
            ..req.settings(&cam)?
        };
        let mem = p.scene.memory();
        let extra = [
            mem.links as f64,
            (mem.geometry + mem.bvh + mem.attributes) as f64,
            load_s,
            0.0,
        ];
        match &p.scene {
            TubeScene::F32(s) => {
                settings.check(s)?;
                d.checkpoint()?;
                time(d, a, s, &cam, &settings, extra)
            }
            TubeScene::Compact(s) => {
                settings.check(s)?;
                d.checkpoint()?;
                time(d, a, s, &cam, &settings, extra)
            }
        }
    })??;
    let (points, links) = match &p.scene {
        TubeScene::F32(s) => (s.points(), s.links()),
        TubeScene::Compact(s) => (s.points(), s.links()),
    };
    let whole = Whole {
        points,
        links,
        load_s,
        file_bytes: None,
    };
    report(d, a, req, threads, &ranks, hits, &whole)
}

/// The whole scene, as rank 0 reports it.
struct Whole {
    points: usize,
    links: usize,
    load_s: f64,
    /// The scene file's size, for a `.gtscene` read in parts.
    file_bytes: Option<u64>,
}

/// Data mode from a `.gtscene`: each rank reads its part of the file
/// ([`crate::dist::Brick::from_file`]), never the whole, and drops the map before timing.
pub fn run_file(d: &Dist, a: &BenchArgs, req: &Request, threads: usize) -> Result<()> {
    if req.volume.is_some() || !req.context.is_empty() {
        anyhow::bail!("under MPI, bench times the tube scene alone: no --volume, --mesh or --clip");
    }
    let t0 = Instant::now();
    let file = crate::job::open_prebuilt_file(req, &a.input)?;
    let load_s = t0.elapsed().as_secs_f64();
    let whole = Whole {
        points: file.file.points(),
        links: file.file.links(),
        load_s,
        file_bytes: Some(file.file.file_bytes()),
    };
    let (ranks, hits) = crate::job::with_threads(Some(threads), || -> Result<_> {
        let cam = crate::job::camera_prebuilt_file(req, &file)?;
        let settings = RenderSettings {
            spp: 1,
            time_limit: None,
            background: [0.0; 3],
            ..req.settings(&cam)?
        };
        // The file moves into the brick: a part drops the map, one rank keeps it mapped.
        let brick = crate::dist::Brick::from_file(d.cluster(), file.file, &settings, &cam)?;
        let build_s = t0.elapsed().as_secs_f64();
        match brick {
            FileBrick::Part(b) => time_brick(d, a, b, &cam, &settings, build_s),
            FileBrick::Compact(b) => time_brick(d, a, b, &cam, &settings, build_s),
        }
    })??;
    report(d, a, req, threads, &ranks, hits, &whole)
}

/// Data mode from a `.gtubes` with a brick index: each rank reads its chunks
/// ([`crate::dist::Brick::from_index`]), never the whole file.
pub fn run_index(
    d: &Dist,
    a: &BenchArgs,
    req: &Request,
    ix: &gtubes_formats::NativeIndex,
    threads: usize,
) -> Result<()> {
    if req.volume.is_some() || !req.context.is_empty() {
        anyhow::bail!("under MPI, bench times the tube scene alone: no --volume, --mesh or --clip");
    }
    let t0 = Instant::now();
    let whole = Whole {
        points: ix.points(),
        links: ix.points() - ix.lines(),
        load_s: 0.0,
        file_bytes: Some(ix.file_bytes()),
    };
    let (ranks, hits) = crate::job::with_threads(Some(threads), || -> Result<_> {
        let cam = req.camera.camera_from_index(ix)?;
        let settings = RenderSettings {
            spp: 1,
            time_limit: None,
            background: [0.0; 3],
            ..req.settings(&cam)?
        };
        let brick = crate::dist::Brick::from_index(d.cluster(), ix, &settings, &cam)?;
        let build_s = t0.elapsed().as_secs_f64();
        time_brick(d, a, brick, &cam, &settings, build_s)
    })??;
    report(d, a, req, threads, &ranks, hits, &whole)
}

/// [`time`] for a brick read from a scene file, after its checkpoint.
fn time_brick<S: Traceable>(
    d: &Dist,
    a: &BenchArgs,
    brick: crate::dist::Brick<S>,
    cam: &Camera,
    settings: &RenderSettings,
    build_s: f64,
) -> Result<(Vec<Vec<f64>>, usize)> {
    let brick = d.checkpoint_brick(brick)?;
    let scene = brick.clipped();
    settings.check(&scene)?;
    let mem = &brick.memory;
    let bytes = (mem.geometry + mem.bvh + mem.attributes) as f64;
    time(
        d,
        a,
        &scene,
        cam,
        settings,
        [mem.links as f64, bytes, build_s, brick.touched_bytes as f64],
    )
}

/// Rank 0 prints the job's figures (`--json`: one line).
fn report(
    d: &Dist,
    a: &BenchArgs,
    req: &Request,
    threads: usize,
    ranks: &[Vec<f64>],
    hits: usize,
    whole: &Whole,
) -> Result<()> {
    if !d.is_root() {
        return Ok(());
    }
    let col = |k: usize| -> Vec<f64> { ranks.iter().map(|r| r[k]).collect() };
    let sum = |k: usize| -> f64 { col(k).iter().sum() };
    let (w, h) = req.camera.size;
    let mode = if d.is_data() { "data" } else { "image" };
    let composite = match (d.is_data(), d.compositing()) {
        (false, _) => "bands",
        (true, gtubes_mpi::Compositing::Gather) => "gather",
        (true, gtubes_mpi::Compositing::DirectSend) => "direct",
    };
    let renderer = format!("{:?}", req.render.renderer).to_lowercase();
    let links = whole.links;
    let root = &ranks[0];
    if a.json {
        let v = json!({
            "harness": "gtubes-mpi", "mpi_mode": mode, "mpi_composite": composite,
            "ranks": ranks.len(),
            "mpi_library": d.cluster().library(), "renderer": renderer, "input": a.input,
            "width": w, "height": h, "threads_per_rank": threads, "frames": a.frames,
            "points": whole.points, "links": links, "load_s": whole.load_s, "hits": hits,
            "file_bytes": whole.file_bytes, "touched_bytes_per_rank": col(9),
            "frame_s": root[0], "cpu_s": sum(1), "composite_s": root[3],
            "bytes_sent_per_frame": sum(4),
            "frame_s_per_rank": col(0), "cpu_s_per_rank": col(1), "render_s_per_rank": col(2),
            "composite_s_per_rank": col(3), "bytes_sent_per_rank": col(4),
            "links_per_rank": col(5), "scene_bytes_per_rank": col(6),
            "peak_rss_bytes_per_rank": col(7), "build_s_per_rank": col(8),
        });
        println!("{v}");
    } else {
        let list = |k: usize, scale: f64, digits: usize| -> String {
            col(k)
                .iter()
                .map(|v| format!("{:.*}", digits, v * scale))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!(
            "input        {}  ({} points, {links} links)",
            a.input, whole.points
        );
        println!(
            "mpi          {} ranks, {mode}-parallel ({composite}), {threads} threads per rank ({})",
            ranks.len(),
            d.cluster().library().lines().next().unwrap_or("")
        );
        println!(
            "image        {w}x{h}, {} frames, {renderer}, {hits} hits",
            a.frames
        );
        println!(
            "frame_s      {:.5}   (median wall at rank 0, barrier to whole image)",
            root[0]
        );
        println!(
            "cpu_s        {:.5}   (median CPU s per frame, summed over ranks)",
            sum(1)
        );
        println!("cpu_s/rank   {}", list(1, 1.0, 5));
        println!("render_s     {}   (per rank, own part)", list(2, 1.0, 5));
        println!(
            "composite_s  {}   (per rank: exchange, blend, gather to rank 0)",
            list(3, 1.0, 5)
        );
        println!(
            "bytes_sent   {:.0} per frame   (per rank: {})",
            sum(4),
            list(4, 1.0, 0)
        );
        println!("links/rank   {}   ({links} links in all)", list(5, 1.0, 0));
        println!(
            "scene_MiB    {}   (geometry + BVH + attributes, per rank)",
            list(6, 1.0 / f64::from(1 << 20), 1)
        );
        println!("peak_rss_MiB {}", list(7, 1.0 / f64::from(1 << 20), 1));
        if let Some(f) = whole.file_bytes {
            println!(
                "touched_MiB  {}   (pages of the {:.1} MiB scene file read, per rank)",
                list(9, 1.0 / f64::from(1 << 20), 1),
                f as f64 / f64::from(1 << 20)
            );
        }
    }
    Ok(())
}

/// Checkpoint, one untimed frame, then `--frames` timed frames; every rank's medians (the
/// [`FIELDS`]; `extra` = links, scene bytes, build seconds, touched bytes) on rank 0, and the
/// hits there. The caller has passed the checkpoint.
fn time<S: Traceable>(
    d: &Dist,
    a: &BenchArgs,
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    extra: [f64; 4],
) -> Result<(Vec<Vec<f64>>, usize)> {
    let c = d.cluster();
    let mut buffers = Buffers::default();
    let frame = |buffers: &mut Buffers| -> Result<(usize, gtubes_mpi::FrameStats)> {
        let (f, stats) = if d.is_data() {
            gtubes_mpi::render_data(c, scene, cam, settings, d.compositing(), buffers)?
        } else {
            gtubes_mpi::render_image(c, scene, cam, settings, buffers)?
        };
        Ok((f.map_or(0, |f| f.hits()), stats))
    };
    let (hits, _) = frame(&mut buffers)?;
    let mut rows: Vec<[f64; 5]> = Vec::with_capacity(a.frames);
    for _ in 0..a.frames {
        c.barrier();
        let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
        let (_, s) = frame(&mut buffers)?;
        let wall = t0.elapsed().as_secs_f64();
        let cpu = rusage::cpu_seconds() - c0;
        rows.push([wall, cpu, s.render_s, s.composite_s, s.bytes_sent as f64]);
    }
    let mut mine: Vec<f64> = (0..5)
        .map(|k| median(&mut rows.iter().map(|r| r[k]).collect::<Vec<_>>()))
        .collect();
    mine.extend([
        extra[0],
        extra[1],
        rusage::peak_rss_bytes() as f64,
        extra[2],
        extra[3],
    ]);
    debug_assert_eq!(mine.len(), FIELDS.len());
    Ok((c.all_gather_f64(&mine)?, hits))
}
