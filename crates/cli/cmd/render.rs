use anyhow::Result;
use gtubes_render::{RendererKind, Tonemap};
use std::path::Path;

use gtubes_request::{Overrides, ToneCurve};

use crate::flags::RenderArgs;
use crate::job;

fn ext(p: &Path) -> Option<String> {
    p.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

pub fn run(a: &RenderArgs) -> Result<()> {
    let ex = crate::request::given(&a.input, &a.explicit);
    let mut o = Overrides::default();
    crate::request::camera(&a.camera, &ex, &mut o);
    crate::request::shading(&a.shading, &ex, &mut o);
    o.style = crate::request::style(&a.style, &ex);
    o.exposure = ex.has("exposure").then_some(a.exposure);
    o.tonemap = ex.has("tonemap").then(|| a.tonemap.into());
    o.background = ex.has("background").then(|| a.background.map(|v| v as f32));
    if ext(&a.output).as_deref() != Some("png") {
        anyhow::bail!("{}: output must be a .png file", a.output.display());
    }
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
        }
    }
    if let Some(p) = &a.hdr {
        if !matches!(ext(p).as_deref(), Some("exr" | "npy")) {
            anyhow::bail!("{}: --hdr must be a .exr or .npy file", p.display());
        }
    }
    if !gtubes_request::is_scene(&a.input)
        && a.style.emission_by.is_some()
        && a.shading.material != crate::flags::MaterialArg::Emissive
    {
        anyhow::bail!("--emission-by needs --material emissive (and --renderer pathtracer)");
    }
    let req = crate::request::open(&a.input, &o)?;
    let mut input = req.load(&job::Stderr)?;
    let (frame, settings, counts) = job::with_threads(a.threads, || -> Result<_> {
        let cam = job::camera(&req, &mut input.tubes)?;
        let scene = job::build_scene(&input.tubes);
        if a.camera.print_camera {
            println!("{}", cam.to_args());
        }
        let settings = req.settings(&cam)?;
        settings.check(&scene)?;
        let stage = crate::progress::Stage::new(format!("rendering {}x{}", cam.width, cam.height));
        let frame = gtubes_render::render_progressive(&scene, &cam, &settings, |done, all| {
            if all > 1 {
                stage.set_message(format!(
                    "rendering {}x{}, frame {done}/{all}",
                    cam.width, cam.height
                ));
            }
        });
        // Counted with the mode the image used (the sweep unless --transparency csg).
        let counts = a.surface_count.as_ref().map(|_| {
            let mode = match settings.transparency {
                gtubes_render::Transparency::Csg => gtubes_render::SurfaceMode::Csg,
                _ => gtubes_render::SurfaceMode::Sweep,
            };
            gtubes_render::surface_counts(&scene, &cam, mode)
        });
        Ok((frame, settings, counts))
    })??;
    if settings.time_limit.is_some() {
        eprintln!(
            "gtubes: {} of {} frames (samples per pixel) within the time limit",
            frame.samples,
            if settings.renderer == RendererKind::Raycast {
                1
            } else {
                settings.spp
            }
        );
    }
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
    // Format errors name the file already.
    gtubes_formats::write_png_rgb8(&a.output, frame.width, frame.height, &png)?;
    let (h, w) = (frame.height as usize, frame.width as usize);
    if let Some(d) = &a.depth {
        gtubes_formats::write_npy_f32(d, &[h, w], &frame.depth)?;
    }
    if let Some(p) = &a.normal {
        gtubes_formats::write_npy_f32(p, &[h, w, 3], &frame.normal)?;
    }
    if let Some(p) = &a.albedo {
        gtubes_formats::write_npy_f32(p, &[h, w, 3], &frame.albedo)?;
    }
    if let (Some(p), Some(c)) = (&a.surface_count, &counts) {
        gtubes_formats::write_npy_f32(p, &[h, w], c)?;
    }
    if let Some(p) = &a.hdr {
        if ext(p).as_deref() == Some("exr") {
            gtubes_formats::write_exr_rgb_f32(p, frame.width, frame.height, &frame.rgb)?;
        } else {
            gtubes_formats::write_npy_f32(p, &[h, w, 3], &frame.rgb)?;
        }
    }
    Ok(())
}
