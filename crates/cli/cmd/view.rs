//! `gtubes view`: the interactive window of `gtubes-viewer`, from the same request as `render`
//! (its meshes, clips, volume and slices included: the viewer loads them through the same
//! library path and draws the same composed scene).
//! Without style rules, a scene file or a camera that needs the points (`near`, `--orbit`,
//! `--elevation`, `--print-camera`), the viewer loads the file itself on a worker thread (the
//! window opens at once; the viewer applies `--radius-scale`); otherwise the tubes are loaded and styled here first, so the window
//! shows exactly what `render` would. The camera is fitted to the tubes' bounds, computed from
//! the points: the viewer builds the one BVH. A prebuilt scene (`.gtscene`, either layout) is
//! memory-mapped by the viewer (no parse, no build): its radii and colours are fixed, so the
//! style flags are refused and the keys that would rebuild say so in the window.

use anyhow::Result;
use gtubes_request::Overrides;
use gtubes_viewer::{Context, InitialView, Input, Script, ViewerOptions};
use std::sync::Arc;

use crate::flags::ViewArgs;
use crate::job;

pub fn run(a: &ViewArgs) -> Result<()> {
    let ex = crate::request::given(&a.input, &a.explicit);
    let mut o = Overrides {
        volume: a.volume.overrides(),
        ..Overrides::default()
    };
    crate::request::camera(&a.camera, &ex, &mut o);
    crate::request::context(&a.context, &ex, &mut o);
    o.style = crate::request::style(&a.style, &ex);
    // For one data file the viewer applies the radius scale itself (its +/- keys change it),
    // so the file stays unstyled and keeps its attributes for the colour keys. A scene file's
    // typed scale replaces its files' own, as in `render`.
    // A prebuilt scene's geometry is fixed: its radius scale stays in the request and is
    // refused there with the other style flags.
    let prebuilt = gtubes_request::prebuilt::is_prebuilt(&a.input);
    let radius_scale = if gtubes_request::is_scene(&a.input) || prebuilt {
        1.0
    } else {
        o.style.radius_scale.take().unwrap_or(1.0)
    };
    o.renderer = ex.has("renderer").then(|| a.renderer.into());
    o.opacity = ex.has("opacity").then_some(a.opacity);
    o.transparency = ex.has("transparency").then(|| a.transparency.into());
    let req = crate::request::open(&a.input, &o)?;
    let c = &req.camera;
    if prebuilt {
        job::check_prebuilt(&req, &a.input)?;
    }
    // Sampled volumes are attributes the viewer's own loader would not add: load through the
    // request then.
    let styled = req
        .data
        .iter()
        .any(|d| d.style.changes_anything() || !d.style.sample.is_empty());
    let posed = c.is_posed() || a.camera.print_camera;
    let mut view = match c.pos {
        Some(pos) => {
            let Some(target) = c.target else {
                anyhow::bail!("gtubes view needs --camera-target with --camera-pos");
            };
            InitialView::LookAt {
                pos,
                target,
                up: c.up(),
            }
        }
        None => InitialView::Fit {
            from: c.view,
            up: c.up(),
        },
    };
    // With context (meshes, a volume), a pose that needs the scene is resolved by the viewer
    // once everything is loaded, against all of it, as `render` resolves it.
    let context = !req.context.is_empty() || req.volume.is_some();
    // A prebuilt scene is mapped by the viewer, so every pose is resolved there (from the
    // outline and centroid the file keeps, as `render` does).
    let deferred = posed && (context || prebuilt) && c.pos.is_none();
    let input = if prebuilt {
        Input::Prebuilt(a.input.clone().into())
    } else if styled || posed || req.scene_file.is_some() {
        let tubes = req.load(&job::Stderr)?.tubes;
        if posed && !deferred {
            // The scene's bounds without building its BVH: every link's box, radii included.
            let bounds = gtubes_mesh::tube_bounds(&tubes);
            let p = c.pose(&tubes, bounds)?;
            if a.camera.print_camera {
                println!("{}", c.camera(&tubes, bounds)?.to_args());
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
    } else if a.input == gtubes_request::DEMO {
        Input::Demo
    } else {
        Input::Path(a.input.clone().into())
    };
    let mut o = ViewerOptions::new(input);
    (o.width, o.height) = c.size;
    o.fovy = c.fovy;
    o.threads = a.threads;
    o.opacity = req.render.opacity;
    o.transparency = req.render.transparency.mode();
    o.renderer = req.render.renderer.kind();
    o.view = view;
    o.radius_scale = radius_scale;
    o.min_pixel_width = req.render.min_pixel_width;
    o.motion_factor = a.motion_factor;
    o.screenshot_dir = a.screenshot_dir.clone();
    o.context = Context {
        spec: req.context.clone(),
        volume: req.volume.clone(),
        materials: req.materials().iter().map(|m| m.material()).collect(),
        base_material: req.render.material,
        pose: deferred.then(|| c.clone()),
    };
    if deferred && a.camera.print_camera {
        eprintln!(
            "gtubes: note: --print-camera: with meshes, a volume or a prebuilt scene the viewer \
             fits the camera after loading them; press C in the window to print it"
        );
    }
    if o.context.materials.is_empty() {
        o.context.materials = Context::default().materials;
    }
    o.script = Script {
        screenshot_after_frames: a
            .screenshot_after_frames
            .or(a.screenshot.as_ref().map(|_| 1)),
        screenshot: a.screenshot.clone(),
        exit_after_frames: a.exit_after_frames,
    };
    gtubes_viewer::run(o)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    /// The bounds `view` fits to are the BVH's, without building one.
    #[test]
    fn tube_bounds_are_the_scene_bounds() {
        for t in [
            gtubes_gen::demo_neuron(7),
            gtubes_gen::y_branch(),
            gtubes_tubes::TubeSet::new(Vec::new(), &[]).unwrap(),
        ] {
            let scene = gtubes_scene::Scene::build(&t);
            let b = gtubes_mesh::tube_bounds(&t);
            assert_eq!(
                (b.min, b.max, b.is_empty()),
                (
                    scene.bounds().min,
                    scene.bounds().max,
                    scene.bounds().is_empty()
                )
            );
        }
    }
}
