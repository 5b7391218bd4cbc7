//! High-level arguments: flags turned into validated library inputs.

use anyhow::{Context, Result};
use gtubes_render::Camera;
use gtubes_tubes::TubeSet;
use std::path::Path;
use std::time::Instant;

use crate::flags::{Explicit, StyleArgs};

/// The input name that selects the built-in demo neuron instead of a file.
pub const DEMO: &str = "demo";

/// A loaded input with its load time.
pub struct Input {
    pub tubes: TubeSet,
    pub load_s: f64,
}

/// Loads a file, or the demo, with no styling; prints the loader's warnings.
pub fn load_raw(input: &str) -> Result<gtubes_formats::Loaded> {
    if input == DEMO {
        let (set, types) = gtubes_gen::demo_neuron_typed(7);
        let mut loaded = gtubes_formats::Loaded::from_tubes(set);
        loaded.point_type = types;
        return Ok(loaded);
    }
    let size = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    let stage =
        crate::progress::Stage::new(format!("loading {input} ({:.1} MB)", size as f64 / 1e6));
    let loaded = gtubes_formats::load(Path::new(input))?;
    drop(stage);
    for w in &loaded.warnings {
        eprintln!("gtubes: warning: {w}");
    }
    Ok(loaded)
}

/// Loads a data file with the style flags, or every data file of a scene file (already read
/// into `scene`) with its own style, flags overriding.
pub fn load_input(
    input: &str,
    scene: Option<&crate::scenefile::SceneFile>,
    style: &StyleArgs,
    explicit: &Explicit,
) -> Result<Input> {
    match scene {
        Some(sc) => sc.load(style, explicit),
        None => load(input, style),
    }
}

/// Loads and applies the style flags (radius, colour, type selection).
pub fn load(input: &str, style: &StyleArgs) -> Result<Input> {
    let t0 = Instant::now();
    let tubes = crate::style::apply(load_raw(input)?, style)?;
    Ok(Input {
        tubes,
        load_s: t0.elapsed().as_secs_f64(),
    })
}

/// Runs `f` on a rayon pool of `threads` workers (all cores by default).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            anyhow::bail!("--threads must be at least 1");
        }
        b = b.num_threads(n);
    }
    Ok(b.build().context("cannot start worker threads")?.install(f))
}

/// Builds the scene, showing progress for big inputs.
pub fn build_scene(tubes: &TubeSet) -> gtubes_scene::Scene {
    let _stage =
        crate::progress::Stage::new(format!("building the BVH over {} links", tubes.len()));
    gtubes_scene::Scene::build(tubes)
}

/// The render settings the shading flags describe, for camera `cam` (default lights and the
/// gradient sky's up axis follow the camera). `bench` forces one sample per frame.
pub fn shading(
    a: &crate::flags::ShadingArgs,
    cam: &Camera,
    background: [f32; 3],
) -> Result<gtubes_render::RenderSettings> {
    use crate::flags::{LightArg, MaterialArg, MaterialChoice, Renderer};
    use gtubes_render::{Light, RendererKind, Sky};
    let renderer = match a.renderer {
        Renderer::Raycast => RendererKind::Raycast,
        Renderer::Scivis => RendererKind::Scivis,
        Renderer::Pathtracer => RendererKind::PathTracer,
    };
    if renderer != RendererKind::PathTracer && a.material != MaterialArg::Diffuse {
        anyhow::bail!("--material needs --renderer pathtracer");
    }
    if renderer == RendererKind::Raycast && !a.light.is_empty() {
        anyhow::bail!("--light needs --renderer scivis or pathtracer (raycast uses an eye light)");
    }
    let up = cam.basis()[2];
    let up = gtubes_math::Vec3::new(up[0] as f32, up[1] as f32, up[2] as f32);
    let lights = a
        .light
        .iter()
        .map(|l| match *l {
            LightArg::Light(l) => l,
            LightArg::GradientSky(k) => Light::Sky(Sky::gradient(up, k)),
        })
        .collect();
    let materials = if a.file_materials.is_empty() {
        let one = MaterialChoice {
            kind: a.material,
            roughness: a.roughness,
            emission: a.emission,
        };
        vec![one.material()]
    } else {
        a.file_materials
            .iter()
            .map(MaterialChoice::material)
            .collect()
    };
    let spp = a.spp.unwrap_or(match renderer {
        RendererKind::Raycast => 1,
        RendererKind::Scivis => 16,
        RendererKind::PathTracer => 64,
    });
    Ok(gtubes_render::RenderSettings {
        renderer,
        background,
        lights,
        materials,
        spp,
        time_limit: a.time_limit,
        seed: a.seed,
        max_depth: a.max_depth,
        ao_samples: a.ao_samples,
        ao_distance: a.ao_distance,
        transparency: transparency(a.transparency),
        opacity: a.opacity,
    })
}

/// The library's transparency mode for the flag.
/// Warns when the path tracer is asked for transparency: it does not composite yet and would
/// draw the tubes opaque without a word. (A warning, not an error: scene files with `opacity`
/// still render, opaque, as they did before transparency.)
pub fn warn_opacity_ignored(settings: &gtubes_render::RenderSettings, scene: &gtubes_scene::Scene) {
    use gtubes_render::{RendererKind, Transparency};
    if settings.renderer == RendererKind::PathTracer
        && settings.transparency != Transparency::Off
        && (settings.opacity < 1.0 || scene.has_transparency())
    {
        eprintln!(
            "gtubes: warning: --renderer pathtracer does not render transparency yet: the tubes \
             are drawn opaque (--renderer raycast or scivis composite them)"
        );
    }
}

pub fn transparency(t: crate::flags::TransparencyArg) -> gtubes_render::Transparency {
    use crate::flags::TransparencyArg as T;
    use gtubes_render::Transparency;
    match t {
        T::Auto => Transparency::Auto,
        T::Exact => Transparency::Exact,
        T::Csg => Transparency::Csg,
        T::Off => Transparency::Off,
    }
}
