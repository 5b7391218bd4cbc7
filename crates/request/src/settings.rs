//! From the render request to the renderer's settings, for a camera: the default lights and the
//! gradient sky's up axis follow the camera.

use gtubes_render::{Camera, Light, RenderSettings, RendererKind, Sky};

use crate::{LightSpec, MaterialKind, Request, RequestError};

pub(crate) fn settings(req: &Request, cam: &Camera) -> Result<RenderSettings, RequestError> {
    let a = &req.render;
    let renderer = a.renderer.kind();
    let materials = req.materials();
    if renderer != RendererKind::PathTracer
        && materials.iter().any(|m| m.kind != MaterialKind::Diffuse)
    {
        return Err(RequestError::Invalid(
            "--material needs --renderer pathtracer".into(),
        ));
    }
    if renderer == RendererKind::Raycast && !a.lights.is_empty() {
        return Err(RequestError::Invalid(
            "--light needs --renderer scivis or pathtracer (raycast uses an eye light)".into(),
        ));
    }
    let up = cam.basis()[2];
    let up = gtubes_math::Vec3::new(up[0] as f32, up[1] as f32, up[2] as f32);
    let lights = a
        .lights
        .iter()
        .map(|l| match *l {
            LightSpec::Light(l) => l,
            LightSpec::GradientSky(k) => Light::Sky(Sky::gradient(up, k)),
        })
        .collect();
    let spp = a.spp.unwrap_or(match renderer {
        RendererKind::Raycast => 1,
        RendererKind::Scivis => 16,
        RendererKind::PathTracer => 64,
    });
    Ok(RenderSettings {
        renderer,
        background: a.background,
        lights,
        materials: materials.iter().map(|m| m.material()).collect(),
        spp,
        time_limit: a.time_limit,
        seed: a.seed,
        max_depth: a.max_depth,
        ao_samples: a.ao_samples,
        ao_distance: a.ao_distance,
        transparency: a.transparency.mode(),
        opacity: a.opacity,
    })
}
