//! `gtubes view`: the interactive window of `gtubes-viewer`. Without style flags the viewer loads
//! the file itself on a worker thread (the window opens at once); with them the tubes are
//! loaded and styled here first, so the window shows exactly what `render` would.

use anyhow::Result;
use gtubes_render::RendererKind;
use gtubes_viewer::{InitialView, Input, ViewerOptions};
use std::sync::Arc;

use crate::flags::{Renderer, ViewArgs};
use crate::job;

pub fn run(a: &ViewArgs) -> Result<()> {
    let s = &a.style;
    let styled = s.radius.is_some()
        || s.radius_by.is_some()
        || s.radius_scale != 1.0
        || s.color_by.is_some()
        || s.color.is_some()
        || s.types.is_some();
    let input = if styled {
        Input::Tubes {
            tubes: Arc::new(job::load(&a.input, s)?.tubes),
            name: a.input.clone(),
        }
    } else if a.input == job::DEMO {
        Input::Demo
    } else {
        Input::Path(a.input.clone().into())
    };
    let mut o = ViewerOptions::new(input);
    (o.width, o.height) = a.camera.size;
    o.fovy = a.camera.fovy;
    o.threads = a.threads;
    o.renderer = match a.renderer {
        Renderer::Raycast => RendererKind::Raycast,
        Renderer::Scivis => RendererKind::Scivis,
        Renderer::Pathtracer => RendererKind::PathTracer,
    };
    o.view = match a.camera.camera_pos {
        Some(pos) => {
            let Some(target) = a.camera.camera_target else {
                anyhow::bail!("gtubes view needs --camera-target with --camera-pos");
            };
            InitialView::LookAt {
                pos,
                target,
                up: a.camera.camera_up,
            }
        }
        None => InitialView::Fit {
            from: a.camera.view,
        },
    };
    gtubes_viewer::run(o)?;
    Ok(())
}
