//! `gtubes view`: the interactive window of `gtubes-viewer`. Without style flags the viewer loads
//! the file itself on a worker thread (the window opens at once); with them, with a scene file,
//! or with a camera preset that needs the points (`near`, `--orbit`, `--elevation`), the tubes
//! are loaded and styled here first, so the window shows exactly what `render` would.

use anyhow::Result;
use gtubes_render::RendererKind;
use gtubes_viewer::{InitialView, Input, ViewerOptions};
use std::sync::Arc;

use crate::flags::{CameraPreset, Renderer, ViewArgs};
use crate::job;

pub fn run(a: &ViewArgs) -> Result<()> {
    let scene_file = crate::scenefile::open(&a.input)?;
    let mut a = a.clone();
    if let Some(sc) = &scene_file {
        sc.apply_view(&mut a);
    }
    let a = &a;
    let s = &a.style;
    let c = &a.camera;
    let styled = s.changes_anything();
    let posed = c.camera_preset != CameraPreset::Far
        || c.orbit != 0.0
        || c.elevation != 0.0
        || c.print_camera;
    let mut view = match c.camera_pos {
        Some(pos) => {
            let Some(target) = c.camera_target else {
                anyhow::bail!("gtubes view needs --camera-target with --camera-pos");
            };
            InitialView::LookAt {
                pos,
                target,
                up: c.camera_up,
            }
        }
        None => InitialView::Fit { from: c.view },
    };
    let input = if styled || posed || scene_file.is_some() {
        let tubes = job::load_input(&a.input, scene_file.as_ref(), s, &a.explicit)?.tubes;
        if posed {
            let bounds = job::build_scene(&tubes).bounds();
            let p = crate::camera::pose(c, &tubes, bounds)?;
            if c.print_camera {
                println!("{}", crate::camera::camera(c, &tubes, bounds)?.to_args());
            }
            view = InitialView::LookAt {
                pos: p.eye,
                target: p.target,
                up: p.up,
            };
        }
        Input::Tubes {
            tubes: Arc::new(tubes),
            name: a.input.clone(),
        }
    } else if a.input == job::DEMO {
        Input::Demo
    } else {
        Input::Path(a.input.clone().into())
    };
    let mut o = ViewerOptions::new(input);
    (o.width, o.height) = c.size;
    o.fovy = c.fovy;
    o.threads = a.threads;
    o.opacity = a.opacity;
    o.transparency = crate::job::transparency(a.transparency);
    o.renderer = match a.renderer {
        Renderer::Raycast => RendererKind::Raycast,
        Renderer::Scivis => RendererKind::Scivis,
        Renderer::Pathtracer => RendererKind::PathTracer,
    };
    o.view = view;
    gtubes_viewer::run(o)?;
    Ok(())
}
