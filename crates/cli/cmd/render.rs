use anyhow::Result;
use gtubes_render::{RenderSettings, RendererKind};

use crate::flags::{RenderArgs, Renderer};
use crate::job;

pub fn run(a: &RenderArgs) -> Result<()> {
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref() != Some("png") {
        anyhow::bail!("{}: output must be a .png file", a.output.display());
    }
    if let Some(d) = &a.depth {
        if d.extension().and_then(|e| e.to_str()) != Some("npy") {
            anyhow::bail!("{}: --depth must be a .npy file", d.display());
        }
    }
    let input = job::load(&a.input, &a.style)?;
    let settings = RenderSettings {
        renderer: match a.renderer {
            Renderer::Raycast => RendererKind::Raycast,
        },
        background: a.background.map(|v| v as f32),
    };
    let frame = job::with_threads(a.threads, || -> Result<_> {
        let scene = job::build_scene(&input.tubes);
        let cam = job::camera(&a.camera, scene.bounds())?;
        let _stage = crate::progress::Stage::new(format!("rendering {}x{}", cam.width, cam.height));
        Ok(gtubes_render::render(&scene, &cam, &settings))
    })??;
    // Format errors name the file already.
    gtubes_formats::write_png_rgb8(&a.output, frame.width, frame.height, &frame.to_srgb8())?;
    if let Some(d) = &a.depth {
        gtubes_formats::write_npy_f32(
            d,
            &[frame.height as usize, frame.width as usize],
            &frame.depth,
        )?;
    }
    Ok(())
}
