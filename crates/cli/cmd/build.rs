//! `gtubes build INPUT -o SCENE.gtscene`: the scene `render INPUT` would build (the same style
//! flags, through the same request), written as a prebuilt scene (`gtubes_request::prebuilt`).

use anyhow::Result;
use std::time::Instant;

use crate::flags::BuildArgs;
use crate::{job, rusage};

pub fn run(a: &BuildArgs) -> Result<()> {
    let ext = a.output.extension().and_then(|e| e.to_str());
    if !ext.is_some_and(|e| e.eq_ignore_ascii_case(gtubes_request::prebuilt::EXTENSION)) {
        anyhow::bail!("{}: the output must be a .gtscene file", a.output.display());
    }
    if gtubes_request::prebuilt::is_prebuilt(&a.input) {
        anyhow::bail!("{}: already a prebuilt scene", a.input);
    }
    let o = gtubes_request::Overrides {
        style: crate::request::style(&a.style, &crate::request::given(&a.input, &a.explicit)),
        ..Default::default()
    };
    let req = crate::request::open(&a.input, &o)?;
    if !req.context.is_empty() || req.volume.is_some() {
        anyhow::bail!(
            "{}: a prebuilt scene holds the tubes only; give the meshes, clips and volume to \
             render",
            a.input
        );
    }
    let input = req.load(&job::Stderr)?;
    let file = super::info::file_info(&a.input, &req)?;
    let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
    let scene = job::with_threads(a.threads, || job::build_scene(&input.tubes))?;
    let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
    let t1 = Instant::now();
    gtubes_request::prebuilt::save(
        &a.output,
        &a.input,
        &input.tubes,
        file.as_ref(),
        &scene,
        &gtubes_scene::SceneOptions::default(),
    )?;
    let size = std::fs::metadata(&a.output).map_or(0, |m| m.len());
    let mem = scene.memory();
    eprintln!(
        "gtubes: wrote {} ({} points, {} links, {:.1} MB, {:.2} B/link geometry + BVH): load \
         {:.2} s, build {build_s:.2} s (cpu {build_cpu:.2} s), write {:.2} s",
        a.output.display(),
        scene.points(),
        scene.links(),
        size as f64 / 1e6,
        mem.bytes_per_link(),
        input.load_s,
        t1.elapsed().as_secs_f64()
    );
    Ok(())
}
