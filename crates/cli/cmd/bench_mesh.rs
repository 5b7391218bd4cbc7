//! `gtubes bench --tessellate`: the tessellated scene (the paper's Table 3 baseline) through the same
//! BVH, renderers (any `--renderer`: the mesh is a `Traceable` scene) and camera as the tube
//! bench, reported the same way (medians of frames, CPU seconds beside wall time), so the two
//! runs compare line by line.

use anyhow::Result;
use serde_json::json;
use std::time::Instant;

use crate::cmd::bench::median;
use gtubes_request::{Loaded, Request};

use crate::flags::BenchArgs;
use crate::{job, rusage};

pub fn run(a: &BenchArgs, req: &Request, input: &Loaded, threads: usize) -> Result<()> {
    let q = a.mesh_quality.quality().map_err(anyhow::Error::msg)?;
    let tubes = &input.tubes;
    let links = tubes.stats().links;
    let r = job::with_threads(Some(threads), || -> Result<_> {
        // The tube scene's bounds, so the fitted camera is the tube bench's camera.
        let cam = req.camera.camera(tubes, gtubes_mesh::tube_bounds(tubes))?;
        if a.camera.print_camera {
            eprintln!("{}", cam.to_args());
        }
        let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
        let mesh = gtubes_mesh::tessellate(tubes, q)?;
        let tess = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
        let (stumps, spheres) = (mesh.stumps, mesh.spheres);
        let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
        let scene = gtubes_mesh::MeshScene::build(mesh, links).map_err(anyhow::Error::msg)?;
        let build = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
        // One sample per frame into reused buffers, as the tube bench times its frames.
        let settings = gtubes_render::RenderSettings {
            spp: 1,
            time_limit: None,
            background: [0.0; 3],
            ..req.settings(&cam)?
        };
        settings.check(&scene)?;
        let mut buffers = gtubes_render::Buffers::with_aovs(gtubes_render::Aovs::DEPTH);
        let hits =
            gtubes_render::render_into(&scene, &cam, &settings, &mut buffers, |_, _| {}).hits();
        let (mut wall, mut cpu) = (Vec::new(), Vec::new());
        for _ in 0..a.frames {
            let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
            std::hint::black_box(gtubes_render::render_into(
                &scene,
                &cam,
                &settings,
                &mut buffers,
                |_, _| {},
            ));
            wall.push(t0.elapsed().as_secs_f64());
            cpu.push(rusage::cpu_seconds() - c0);
        }
        Ok((
            scene.memory(),
            scene.triangles(),
            scene.vertices(),
            (stumps, spheres),
            tess,
            build,
            hits,
            median(&mut wall),
            median(&mut cpu),
        ))
    })??;
    let (mem, tris, verts, (stumps, spheres), tess, build, hits, frame_s, cpu_s) = r;
    let (w, h) = req.camera.size;
    let rays = w as f64 * h as f64;
    let mrays = rays / frame_s * 1e-6;
    let mrays_cpu = rays / (cpu_s / threads as f64) * 1e-6;
    if a.json {
        let v = json!({
            "harness": "gtubes-mesh",
            "renderer": format!("{:?}", req.render.renderer).to_lowercase(), "input": a.input,
            "quality": q.name(), "sides": q.sides(), "sphere_stacks": q.sphere_stacks(),
            "caps": q.caps(), "width": w, "height": h, "threads": threads,
            "points": tubes.len(), "links": links, "stumps": stumps, "spheres": spheres,
            "triangles": tris, "vertices": verts,
            "load_s": input.load_s, "tessellate_s": tess.0, "tessellate_cpu_s": tess.1,
            "build_s": build.0, "build_cpu_s": build.1,
            "frame_s": frame_s, "cpu_s": cpu_s, "fps": 1.0 / frame_s,
            "mrays_per_s": mrays, "mrays_cpu": mrays_cpu, "hits": hits,
            "bytes": mem.total(), "bytes_per_link": mem.bytes_per_link(),
            "vertex_bytes": mem.vertices, "index_bytes": mem.indices, "bvh_bytes": mem.bvh,
            "attribute_bytes": mem.attributes,
            "peak_rss_bytes": rusage::peak_rss_bytes(),
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "input        {}  ({} points, {links} links)",
        a.input,
        tubes.len()
    );
    println!(
        "mesh         {} ({} sides, {} sphere stacks, caps {}): {tris} triangles, {verts} vertices",
        q.name(),
        q.sides(),
        q.sphere_stacks(),
        q.caps()
    );
    println!("             {spheres} spheres, {stumps} stumps");
    println!(
        "image        {w}x{h}, {threads} threads, {} frames",
        a.frames
    );
    println!("load_s       {:.4}", input.load_s);
    println!("tessellate_s {:.4}   (cpu {:.4} s)", tess.0, tess.1);
    println!("build_s      {:.4}   (cpu {:.4} s)", build.0, build.1);
    super::bench::print_timing(frame_s, cpu_s, threads, (w, h), hits);
    println!(
        "bytes/link   {:.2}   (vertices {} + indices {} + BVH {} bytes; normals and colours {} more)",
        mem.bytes_per_link(),
        mem.vertices,
        mem.indices,
        mem.bvh,
        mem.attributes
    );
    println!(
        "peak_rss_MiB {:.1}",
        rusage::peak_rss_bytes() as f64 / (1 << 20) as f64
    );
    Ok(())
}
