use anyhow::Result;
use gtubes_formats::{ImageFormat, Staged};
use gtubes_render::{RendererKind, Tonemap};
use std::path::{Path, PathBuf};

use gtubes_request::{Overrides, ToneCurve};

use crate::flags::RenderArgs;
use crate::job;

fn ext(p: &Path) -> Option<String> {
    p.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// The image and the extra outputs, formats checked (nothing touched on disk yet).
struct Outputs {
    image: ImageFormat,
    /// (flag, path) of the float32 `.npy` AOVs.
    aovs: Vec<(&'static str, PathBuf)>,
    /// `--hdr`: `.exr` or `.npy`.
    hdr: Option<ImageFormat>,
}

impl Outputs {
    fn check(a: &RenderArgs) -> Result<Outputs> {
        let image = ImageFormat::of(&a.output)?;
        let mut aovs = Vec::new();
        for (flag, p) in [
            ("--depth", &a.depth),
            ("--normal", &a.normal),
            ("--albedo", &a.albedo),
            ("--surface-count", &a.surface_count),
        ] {
            if let Some(p) = p {
                if ext(p).as_deref() != Some("npy") {
                    anyhow::bail!("{}: {flag} must be a .npy file", p.display());
                }
                aovs.push((flag, p.clone()));
            }
        }
        let hdr = match &a.hdr {
            Some(p) => match ImageFormat::of(p) {
                Ok(f @ (ImageFormat::Exr | ImageFormat::Npy)) => Some(f),
                _ => anyhow::bail!("{}: --hdr must be a .exr or .npy file", p.display()),
            },
            None => None,
        };
        Ok(Outputs { image, aovs, hdr })
    }

    /// Bytes per pixel the outputs allocate beside the render's buffers (the PNG's 8-bit
    /// copy, the surface counts); the float outputs are streamed from the frame.
    fn bytes_per_pixel(&self, a: &RenderArgs) -> u64 {
        let png = if self.image == ImageFormat::Png { 3 } else { 0 };
        png + if a.surface_count.is_some() { 4 } else { 0 }
    }

    /// Every path, in the order they are written.
    fn paths<'a>(&'a self, a: &'a RenderArgs) -> impl Iterator<Item = &'a Path> {
        std::iter::once(a.output.as_path())
            .chain(self.aovs.iter().map(|(_, p)| p.as_path()))
            .chain(a.hdr.as_deref())
    }
}

pub fn run(a: &RenderArgs) -> Result<()> {
    // Under MPI every rank runs all of this; rank 0 alone writes (crate::dist).
    let dist = crate::dist::Dist::start(a.mpi_mode, a.mpi_composite)?;
    let r = run_on(a, dist.as_ref());
    crate::dist::Dist::finish(dist.as_ref(), r)
}

fn run_on(a: &RenderArgs, dist: Option<&crate::dist::Dist>) -> Result<()> {
    let root = dist.is_none_or(|d| d.is_root());
    let ex = crate::request::given(&a.input, &a.explicit);
    let mut o = Overrides {
        volume: a.volume.overrides(),
        layout: a.layout,
        ..Overrides::default()
    };
    crate::request::camera(&a.camera, &ex, &mut o);
    crate::request::shading(&a.shading, &ex, &mut o);
    // Data mode composites one sample per pixel: without a typed --spp it renders one (the
    // renderers' defaults take several), and says so once; a typed --spp above 1 is refused.
    if dist.is_some_and(|d| d.is_data()) && o.spp.is_none() && a.shading.time_limit.is_none() {
        o.spp = Some(1);
        if root {
            eprintln!(
                "gtubes: note: --mpi-mode data composites one sample per pixel, so this renders \
                 --spp 1 (no anti-aliasing; --mpi-mode image renders the default samples)"
            );
        }
    }
    crate::request::context(&a.context, &ex, &mut o);
    o.style = crate::request::style(&a.style, &ex);
    o.exposure = ex.has("exposure").then_some(a.exposure);
    o.tonemap = ex.has("tonemap").then(|| a.tonemap.into());
    o.background = ex.has("background").then(|| a.background.map(|v| v as f32));
    let outputs = Outputs::check(a)?;
    if outputs.image != ImageFormat::Png {
        for flag in ["exposure", "tonemap"] {
            if a.explicit.has(flag) {
                anyhow::bail!(
                    "--{flag} shapes the PNG only; {} holds linear radiance (write a .png, or \
                     add --hdr beside one)",
                    a.output.display()
                );
            }
        }
    }
    if !gtubes_request::is_scene(&a.input)
        && a.style.emission_by.is_some()
        && a.shading.material != crate::flags::MaterialArg::Emissive
    {
        anyhow::bail!("--emission-by needs --material emissive (and --renderer pathtracer)");
    }
    let req = crate::request::open(&a.input, &o)?;
    // What was typed for another renderer can only be a mistake (a scene file's values for
    // another renderer were dropped with a note by the request already).
    gtubes_request::check_used(req.render.renderer, |f| a.explicit.has(f))?;
    let (w, h) = req.camera.size;
    job::check_image_memory(w, h, outputs.bytes_per_pixel(a))?;
    // Every output checked (directory, name, duplicates) and staged before any work.
    let mut staged = Staged::new();
    let mut temps = Vec::new();
    for p in outputs.paths(a).filter(|_| root) {
        temps.push(staged.add(p)?);
    }
    let data = dist.is_some_and(|d| d.is_data());
    let (frame, settings, counts) = if data && gtubes_request::prebuilt::is_prebuilt(&a.input) {
        // Data-parallel from a scene file: each rank reads its part of it, never the whole.
        let d = dist.expect("data mode runs under MPI");
        let file = job::open_prebuilt_file(&req, &a.input)?;
        let extras: Vec<&str> = [
            (req.volume.is_some(), "--volume"),
            (a.surface_count.is_some(), "--surface-count"),
        ]
        .into_iter()
        .filter_map(|(given, flag)| given.then_some(flag))
        .collect();
        let (frame, settings) = job::with_threads(a.threads, || -> Result<_> {
            let cam = job::camera_prebuilt_file(&req, &file)?;
            if a.camera.print_camera && root {
                println!("{}", cam.to_args());
            }
            let settings = req.settings(&cam)?;
            let frame = d.draw_data_file(&req, file, &cam, &settings, &extras)?;
            Ok((frame, settings))
        })??;
        (frame, settings, None)
    } else if let Some(ix) = match data {
        true => job::open_native_index(&req)?,
        false => None,
    } {
        // Data-parallel from a `.gtubes` with a brick index: each rank reads its chunks.
        let d = dist.expect("data mode runs under MPI");
        let extras: Vec<&str> = [
            (req.volume.is_some(), "--volume"),
            (a.surface_count.is_some(), "--surface-count"),
        ]
        .into_iter()
        .filter_map(|(given, flag)| given.then_some(flag))
        .collect();
        let (frame, settings) = job::with_threads(a.threads, || -> Result<_> {
            let cam = req.camera.camera_from_index(&ix)?;
            if a.camera.print_camera && root {
                println!("{}", cam.to_args());
            }
            let settings = req.settings(&cam)?;
            let frame = d.draw_data_index(&req, &ix, &cam, &settings, &extras)?;
            Ok((frame, settings))
        })??;
        (frame, settings, None)
    } else {
        let prebuilt = job::open_prebuilt(&req, &a.input, a.layout)?;
        let mut input = match prebuilt {
            Some(_) => None,
            None => Some(req.load(&job::Stderr)?),
        };
        let volume = match &req.volume {
            Some(v) => Some(v.load(&job::Stderr)?),
            None => None,
        };
        job::with_threads(a.threads, || -> Result<_> {
            let meshes = req.context.load_meshes(&job::Stderr)?;
            let cam = match (&prebuilt, &mut input) {
                (Some(p), _) => job::camera_prebuilt(&req, p, &meshes, volume.as_ref())?,
                (None, Some(input)) => {
                    job::camera(&req, &mut input.tubes, &meshes, volume.as_ref())?
                }
                (None, None) => unreachable!("tubes are loaded when there is no prebuilt scene"),
            };
            if a.camera.print_camera && root {
                println!("{}", cam.to_args());
            }
            let mut settings = req.settings(&cam)?;
            if let Some(d) = dist.filter(|d| d.is_data()) {
                let Some(input) = &input else {
                    unreachable!("data mode reads a prebuilt scene in parts, above");
                };
                let extras: Vec<&str> = [
                    (volume.is_some(), "--volume"),
                    (a.surface_count.is_some(), "--surface-count"),
                ]
                .into_iter()
                .filter_map(|(given, flag)| given.then_some(flag))
                .collect();
                let frame = d.draw_data(&req, &input.tubes, &cam, &settings, &extras)?;
                return Ok((frame, settings, None));
            }
            let built = match (prebuilt, &input) {
                (Some(p), _) => job::assemble_prebuilt(&req, p.scene, meshes, &mut settings)?,
                (None, Some(input)) => job::build(&req, &input.tubes, meshes, &mut settings)?,
                (None, None) => unreachable!("tubes are loaded when there is no prebuilt scene"),
            };
            // Each combination monomorphised: the tube-only scene stays the plain `Scene`.
            match (volume, built) {
                (Some(v), job::Built::Tubes(t)) => {
                    let scene = job::with_volume(*t, v, &mut settings);
                    draw(a, &scene, &cam, settings, dist)
                }
                (Some(v), job::Built::World(w)) => {
                    let scene = job::world_with_volume(*w, v, &mut settings);
                    draw(a, &scene, &cam, settings, dist)
                }
                (None, job::Built::Tubes(t)) => draw(a, &*t, &cam, settings, dist),
                (None, job::Built::World(w)) => draw(a, &*w, &cam, settings, dist),
                (None, job::Built::Compact(c)) => draw(a, &*c, &cam, settings, dist),
                (Some(_), job::Built::Compact(_)) => {
                    unreachable!("job::build refuses a volume with the compact layout")
                }
            }
        })??
    };
    if !root {
        return Ok(());
    }
    if settings.time_limit.is_some() {
        eprintln!(
            "gtubes: {} of {} frames (samples per pixel) within the time limit",
            frame.samples, settings.spp
        );
    }
    // Format errors name the file; they name the temporary file, so say which output it is.
    let named = |p: &Path| {
        let p = p.display().to_string();
        move |e: gtubes_formats::FormatError| anyhow::anyhow!("writing {p}: {e}")
    };
    let (hh, ww) = (frame.height as usize, frame.width as usize);
    let mut temp = temps.iter();
    let mut next = || temp.next().expect("one temporary file per output");
    let image = next();
    match outputs.image {
        ImageFormat::Png => {
            let tonemap = match req.render.tonemap {
                ToneCurve::Clamp => Tonemap::Clamp,
                ToneCurve::Aces => Tonemap::Aces,
                ToneCurve::Auto if settings.renderer == RendererKind::PathTracer => Tonemap::Aces,
                ToneCurve::Auto => Tonemap::Clamp,
            };
            let exposure = req.render.exposure;
            let png = if exposure == 0.0 && tonemap == Tonemap::Clamp {
                frame.to_srgb8()
            } else {
                frame.to_srgb8_tonemapped(exposure, tonemap)
            };
            gtubes_formats::write_png_rgb8(image, frame.width, frame.height, &png)
        }
        ImageFormat::Exr => {
            gtubes_formats::write_exr_rgb_f32(image, frame.width, frame.height, &frame.rgb)
        }
        ImageFormat::Npy => gtubes_formats::write_npy_f32(image, &[hh, ww, 3], &frame.rgb),
    }
    .map_err(named(&a.output))?;
    for (flag, p) in &outputs.aovs {
        let (shape, data): (&[usize], &[f32]) = match *flag {
            "--depth" => (&[hh, ww], &frame.depth),
            "--normal" => (&[hh, ww, 3], &frame.normal),
            "--albedo" => (&[hh, ww, 3], &frame.albedo),
            _ => (&[hh, ww], counts.as_deref().unwrap_or_default()),
        };
        gtubes_formats::write_npy_f32(next(), shape, data).map_err(named(p))?;
    }
    if let (Some(p), Some(format)) = (&a.hdr, outputs.hdr) {
        let t = next();
        if format == ImageFormat::Exr {
            gtubes_formats::write_exr_rgb_f32(t, frame.width, frame.height, &frame.rgb)
        } else {
            gtubes_formats::write_npy_f32(t, &[hh, ww, 3], &frame.rgb)
        }
        .map_err(named(p))?;
    }
    // All written: publish them together (a failure above removed every temporary file).
    staged.commit()?;
    Ok(())
}

/// Renders `scene` (the tubes, or the tubes with a volume) with the progress stage, and counts
/// surfaces for `--surface-count`.
fn draw<S: gtubes_render::Traceable>(
    a: &RenderArgs,
    scene: &S,
    cam: &gtubes_render::Camera,
    settings: gtubes_render::RenderSettings,
    dist: Option<&crate::dist::Dist>,
) -> Result<(
    gtubes_render::Frame,
    gtubes_render::RenderSettings,
    Option<Vec<f32>>,
)> {
    settings.check(scene)?;
    let stage = crate::progress::Stage::new(format!("rendering {}x{}", cam.width, cam.height));
    let frame = match dist {
        Some(d) => d.draw_image(scene, cam, &settings)?,
        None => gtubes_render::render_progressive(scene, cam, &settings, |done, all| {
            if all > 1 {
                stage.set_message(format!(
                    "rendering {}x{}, frame {done}/{all}",
                    cam.width, cam.height
                ));
            }
        }),
    };
    let root = dist.is_none_or(|d| d.is_root());
    // Counted with the mode the image used (the sweep unless --transparency csg).
    let counts = a.surface_count.as_ref().filter(|_| root).map(|_| {
        let mode = match settings.transparency {
            gtubes_render::Transparency::Csg => gtubes_render::SurfaceMode::Csg,
            _ => gtubes_render::SurfaceMode::Sweep,
        };
        gtubes_render::surface_counts(scene, cam, mode)
    });
    Ok((frame, settings, counts))
}
