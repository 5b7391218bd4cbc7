//! From the render request to the renderer's settings, for a camera: the default lights and the
//! gradient sky's up axis follow the camera.

use gtubes_render::{Camera, Light, RenderSettings, RendererKind, Sky};

use crate::{LightSpec, MaterialKind, Renderer, Request, RequestError};

/// Samples per pixel when none are asked for. The ray caster takes 4 jittered samples (sample
/// 0 through the pixel centre), enough to smooth silhouettes at a quarter of scivis' cost;
/// `gtubes bench` times one sample per pixel whatever this says.
pub fn default_spp(renderer: Renderer) -> u32 {
    match renderer {
        Renderer::Raycast => 4,
        Renderer::Scivis => 16,
        Renderer::Pathtracer => 64,
    }
}

/// The settings only some renderers read, by the field name of their flag (`ao_samples` is
/// `--ao-samples`, `max_depth` the scene file's `max_depth`), with the renderers that read them.
/// Every other setting is read by every renderer.
pub const RENDERER_ONLY: &[(&str, &[Renderer])] = &[
    ("ao_samples", &[Renderer::Scivis]),
    ("ao_distance", &[Renderer::Scivis]),
    ("max_depth", &[Renderer::Pathtracer]),
    ("roughness", &[Renderer::Pathtracer]),
    ("emission", &[Renderer::Pathtracer]),
    ("light", &[Renderer::Scivis, Renderer::Pathtracer]),
];

/// Refuses settings a front end was given explicitly (`given(field name)`, e.g. the flags typed
/// on a command line) that `renderer` would not read: they can only be a mistake. Values that
/// merely come from a scene file written for another renderer are dropped with a note by
/// [`Request::apply`] instead.
pub fn check_used(renderer: Renderer, given: impl Fn(&str) -> bool) -> Result<(), RequestError> {
    for (field, readers) in RENDERER_ONLY {
        if given(field) && !readers.contains(&renderer) {
            let names: Vec<&str> = readers.iter().map(|r| r.name()).collect();
            return Err(RequestError::Invalid(format!(
                "--{} is used by --renderer {} only; the {} renderer would ignore it",
                field.replace('_', "-"),
                names.join(" or "),
                renderer.name()
            )));
        }
    }
    Ok(())
}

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
    let spp = a.spp.unwrap_or(default_spp(a.renderer));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn given_settings_a_renderer_ignores_are_refused() {
        let typed = |names: &'static [&'static str]| move |f: &str| names.contains(&f);
        let e = check_used(Renderer::Raycast, typed(&["ao_samples", "spp"])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--ao-samples is used by --renderer scivis only; the raycast renderer would ignore it"
        );
        assert!(check_used(Renderer::Scivis, typed(&["ao_samples", "ao_distance"])).is_ok());
        assert!(check_used(Renderer::Scivis, typed(&["max_depth"])).is_err());
        let e = check_used(Renderer::Raycast, typed(&["light"])).unwrap_err();
        assert!(e.to_string().contains("scivis or pathtracer"), "{e}");
        assert!(check_used(Renderer::Pathtracer, typed(&["light", "roughness"])).is_ok());
        assert!(check_used(Renderer::Raycast, typed(&["spp", "seed", "opacity"])).is_ok());
    }
}
