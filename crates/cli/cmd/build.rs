//! `gtubes build INPUT -o SCENE.gtscene`: the scene `render INPUT` would build (the same style
//! flags, through the same request), written as a prebuilt scene (`gtubes_request::prebuilt`).

use anyhow::Result;
use std::time::Instant;

use gtubes_scene::BuildStage;
use gtubes_tubes::NO_PARENT;

use crate::flags::BuildArgs;
use crate::{job, rusage};

/// Inputs of more links than this are built in buckets unless `--in-memory` says otherwise:
/// the in-memory build's ~90 B per link would pass 1 GiB over the finished scene's ~34.
const AUTO_BUCKETED: usize = 8 << 20;
/// Links per bucket by default: one bucket's build then needs ~400 MB.
const BUCKET_LINKS: usize = 4 << 20;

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
    // A `.gtubes` input built in buckets is used in place: mapped, checked as the loader
    // checks it, never copied (peak memory the build's, not the input's 20 B per point).
    let t_map = Instant::now();
    let may_bucket = a.bucket_links.is_some() || !a.in_memory;
    if let Some(m) = may_bucket
        .then(|| req.open_mapped(&job::Stderr))
        .transpose()?
        .flatten()
    {
        let links = m.points() - m.lines();
        if let Some(bucket) = bucket_size(a, links) {
            let compact = compact_for(a, &m);
            let load_s = t_map.elapsed().as_secs_f64();
            return bucketed(a, compact, "mapped and checked", load_s, |progress| {
                gtubes_request::prebuilt::build_mapped(
                    &a.output,
                    &a.input,
                    &m,
                    &opts_default(),
                    bucket,
                    compact,
                    progress,
                )
            });
        }
    }
    // An input in another format than `.gtubes` built in buckets is converted in pieces into
    // a temporary `.gtubes` beside the output (on Unix a file without a name), which is then
    // built in place: peak memory the build's, whatever the input's size.
    if let Some((s, rule)) = may_bucket
        .then(|| req.open_streamed())
        .transpose()?
        .flatten()
    {
        if let Some(bucket) = bucket_size(a, s.points_at_most()) {
            let t = Instant::now();
            let msg = format!(
                "converting {} ({:.1} MB) to a temporary .gtubes",
                s.name(),
                s.file_bytes() as f64 / 1e6
            );
            let bar = crate::progress::Bar::new(msg.as_str(), s.file_bytes());
            let converted = gtubes_request::prebuilt::convert(
                &a.output,
                &s,
                &rule,
                &job::Stderr,
                &|done, total| bar.set(&msg, done, total),
            )?;
            drop((bar, s));
            let compact = compact_for(a, &converted.mapped);
            let read_s = t.elapsed().as_secs_f64();
            return bucketed(a, compact, "converted", read_s, |progress| {
                gtubes_request::prebuilt::build_converted(
                    &a.output,
                    &a.input,
                    &converted,
                    &opts_default(),
                    bucket,
                    compact,
                    progress,
                )
            });
        }
    }
    let input = req.load(&job::Stderr)?;
    let file = super::info::file_info(&a.input, &req)?;
    let links = input
        .tubes
        .parent()
        .iter()
        .filter(|&&p| p != NO_PARENT)
        .count();
    let opts = opts_default();
    let compact = a
        .layout
        .unwrap_or_default()
        .is_compact(&input.tubes, gtubes_request::layout::physical_memory());
    if let Some(bucket) = bucket_size(a, links) {
        return bucketed(a, compact, "load", input.load_s, |progress| {
            gtubes_request::prebuilt::build_bucketed(
                &a.output,
                &a.input,
                &input.tubes,
                file.as_ref(),
                &opts,
                bucket,
                compact,
                progress,
            )
        });
    }
    let layout = if compact { "compact" } else { "f32" };
    let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
    let scene = job::with_threads(a.threads, || -> Result<_> {
        Ok(if compact {
            let _stage = crate::progress::Stage::new(format!(
                "building the compact scene over {} links",
                input.tubes.len()
            ));
            gtubes_request::layout::TubeScene::Compact(gtubes_scene::CompactScene::build_with(
                &input.tubes,
                &opts,
            )?)
        } else {
            gtubes_request::layout::TubeScene::F32(job::build_scene(&input.tubes))
        })
    })??;
    let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
    let t1 = Instant::now();
    gtubes_request::prebuilt::save(
        &a.output,
        &a.input,
        &input.tubes,
        file.as_ref(),
        &scene,
        &opts,
    )?;
    let size = std::fs::metadata(&a.output).map_or(0, |m| m.len());
    let mem = scene.memory();
    let snap = match &scene {
        gtubes_request::layout::TubeScene::Compact(c) => snap_note(c.snap()),
        _ => String::new(),
    };
    eprintln!(
        "gtubes: wrote {} ({layout}, {} points, {} links, {:.1} MB, {:.2} B/link geometry + \
         BVH{snap}): load {:.2} s, build {build_s:.2} s (cpu {build_cpu:.2} s), write {:.2} s",
        a.output.display(),
        scene.points(),
        mem.links,
        size as f64 / 1e6,
        mem.bytes_per_link(),
        input.load_s,
        t1.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Whether the scene of the mapped `m` is built compact (`--layout`, or auto by its size).
fn compact_for(a: &BuildArgs, m: &gtubes_formats::MappedNative) -> bool {
    a.layout.unwrap_or_default().is_compact_for(
        &gtubes_request::prebuilt::mapped_unbuilt(m),
        gtubes_request::layout::physical_memory(),
    )
}

/// The build options of `gtubes build`.
fn opts_default() -> gtubes_scene::SceneOptions {
    gtubes_scene::SceneOptions::default()
}

/// The bucket size when the build of `links` links goes in buckets: `--bucket-links`, else
/// [`BUCKET_LINKS`] above [`AUTO_BUCKETED`] links unless `--in-memory`.
fn bucket_size(a: &BuildArgs, links: usize) -> Option<usize> {
    match (a.bucket_links, a.in_memory) {
        (Some(b), _) => Some(b as usize),
        (None, false) if links > AUTO_BUCKETED => Some(BUCKET_LINKS),
        _ => None,
    }
}

/// The bucketed build by `build` (told of progress), with a bar and the summary line;
/// `read` says how the input was read, in `read_s` seconds.
fn bucketed(
    a: &BuildArgs,
    compact: bool,
    read: &str,
    read_s: f64,
    build: impl FnOnce(
            &(dyn Fn(BuildStage, u64, u64) + Sync),
        ) -> Result<gtubes_scene::BucketedBuild, gtubes_request::RequestError>
        + Send,
) -> Result<()> {
    let layout = if compact { "compact" } else { "f32" };
    let (c0, t0) = (rusage::cpu_seconds(), Instant::now());
    let bar = crate::progress::Bar::new("scanning", 1);
    let progress = |stage: BuildStage, done: u64, total: u64| {
        let msg = match stage {
            BuildStage::Scan => "scanning the links",
            BuildStage::Build => "building the buckets",
            BuildStage::Link if compact => "encoding the buckets",
            BuildStage::Link => "linking predecessors",
        };
        bar.set(msg, done, total);
    };
    let built = job::with_threads(a.threads, || build(&progress))??;
    drop(bar);
    let (build_s, build_cpu) = (t0.elapsed().as_secs_f64(), rusage::cpu_seconds() - c0);
    let size = std::fs::metadata(&a.output).map_or(0, |m| m.len());
    eprintln!(
        "gtubes: wrote {} ({layout}, {} points, {} links, {:.1} MB, {:.2} B/link geometry + \
         BVH, {} bucket{} of at most {} links{}): {read} {read_s:.2} s, build and write \
         {build_s:.2} s (cpu {build_cpu:.2} s)",
        a.output.display(),
        built.points,
        built.memory.links,
        size as f64 / 1e6,
        built.memory.bytes_per_link(),
        built.buckets,
        if built.buckets == 1 { "" } else { "s" },
        built.largest_bucket,
        built.compact.map_or(String::new(), |(s, _)| snap_note(s)),
    );
    Ok(())
}

/// The snap of a compact scene, for the summary line.
fn snap_note(s: gtubes_scene::SnapReport) -> String {
    format!(
        ", snapped to a grid of step {:e}, largest move {:e}",
        s.step, s.max_displacement
    )
}
