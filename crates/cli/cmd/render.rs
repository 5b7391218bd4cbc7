use anyhow::Result;
use gtubes_render::{RendererKind, Tonemap};
use std::path::Path;

use crate::flags::{RenderArgs, TonemapArg};
use crate::job;

fn ext(p: &Path) -> Option<String> {
    p.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

pub fn run(a: &RenderArgs) -> Result<()> {
    let scene_file = crate::scenefile::open(&a.input)?;
    let mut a = a.clone();
    if let Some(sc) = &scene_file {
        sc.apply_render(&mut a);
    }
    let a = &a;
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
    let input = job::load_input(&a.input, scene_file.as_ref(), &a.style, &a.explicit)?;
    let background = a.background.map(|v| v as f32);
    let (frame, settings, counts) = job::with_threads(a.threads, || -> Result<_> {
        let scene = job::build_scene(&input.tubes);
        let cam = crate::camera::camera(&a.camera, &input.tubes, scene.bounds())?;
        if a.camera.print_camera {
            println!("{}", cam.to_args());
        }
        let settings = job::shading(&a.shading, &cam, background)?;
        settings.check(&scene)?;
        job::warn_opacity_ignored(&settings, &scene);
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
    let tonemap = match a.tonemap {
        TonemapArg::Clamp => Tonemap::Clamp,
        TonemapArg::Aces => Tonemap::Aces,
        TonemapArg::Auto if settings.renderer == RendererKind::PathTracer => Tonemap::Aces,
        TonemapArg::Auto => Tonemap::Clamp,
    };
    let png = if a.exposure == 0.0 && tonemap == Tonemap::Clamp {
        frame.to_srgb8()
    } else {
        frame.to_srgb8_tonemapped(a.exposure, tonemap)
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
