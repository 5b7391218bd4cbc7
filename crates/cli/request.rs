//! High-level arguments: the parsed flags turned into the library's typed
//! [`gtubes_request::Request`] (ripgrep's `hiargs`). For a plain data file every flag's value is
//! used; for a scene file only the flags typed on the command line replace its values.

use anyhow::Result;
use gtubes_request::{Overrides, Request, StyleOverrides};

use crate::flags::{
    CameraArgs, CameraPreset, ContextArgs, Explicit, MaterialArg, Renderer, ShadingArgs, StyleArgs,
    TonemapArg, TransparencyArg,
};

impl From<Renderer> for gtubes_request::Renderer {
    fn from(r: Renderer) -> Self {
        match r {
            Renderer::Raycast => Self::Raycast,
            Renderer::Scivis => Self::Scivis,
            Renderer::Pathtracer => Self::Pathtracer,
        }
    }
}

impl From<TransparencyArg> for gtubes_request::TransparencyMode {
    fn from(t: TransparencyArg) -> Self {
        match t {
            TransparencyArg::Auto => Self::Auto,
            TransparencyArg::Exact => Self::Exact,
            TransparencyArg::Csg => Self::Csg,
            TransparencyArg::Off => Self::Off,
        }
    }
}

impl From<MaterialArg> for gtubes_request::MaterialKind {
    fn from(m: MaterialArg) -> Self {
        match m {
            MaterialArg::Diffuse => Self::Diffuse,
            MaterialArg::Metal => Self::Metal,
            MaterialArg::Plastic => Self::Plastic,
            MaterialArg::Glass => Self::Glass,
            MaterialArg::Emissive => Self::Emissive,
        }
    }
}

impl From<TonemapArg> for gtubes_request::ToneCurve {
    fn from(t: TonemapArg) -> Self {
        match t {
            TonemapArg::Auto => Self::Auto,
            TonemapArg::Clamp => Self::Clamp,
            TonemapArg::Aces => Self::Aces,
        }
    }
}

impl From<CameraPreset> for gtubes_request::CameraPreset {
    fn from(p: CameraPreset) -> Self {
        match p {
            CameraPreset::Far => Self::Far,
            CameraPreset::Peers => Self::Peers,
            CameraPreset::Near => Self::Near,
        }
    }
}

/// `Some(value)` of a flag with a default when it counts as given.
macro_rules! given {
    ($ex:expr, $a:expr, $f:ident) => {
        $ex.has(stringify!($f)).then(|| $a.$f.clone())
    };
    ($ex:expr, $a:expr, $f:ident, $conv:expr) => {
        $ex.has(stringify!($f)).then(|| $conv($a.$f.clone()))
    };
}

/// The value of an optional flag when it counts as given.
macro_rules! given_opt {
    ($ex:expr, $a:expr, $f:ident) => {
        $ex.has(stringify!($f)).then(|| $a.$f.clone()).flatten()
    };
}

/// The camera flags.
pub fn camera(a: &CameraArgs, ex: &Explicit, o: &mut Overrides) {
    o.size = given!(ex, a, size);
    o.camera_pos = given_opt!(ex, a, camera_pos);
    o.camera_target = given_opt!(ex, a, camera_target);
    o.camera_up = given_opt!(ex, a, camera_up);
    o.fovy = given!(ex, a, fovy);
    o.view = given_opt!(ex, a, view);
    o.camera_preset = given_opt!(ex, a, camera_preset).map(Into::into);
    o.min_pixel_width = given_opt!(ex, a, min_pixel_width);
    o.orbit = given!(ex, a, orbit);
    o.elevation = given!(ex, a, elevation);
}

/// The style flags.
pub fn style(a: &StyleArgs, ex: &Explicit) -> StyleOverrides {
    StyleOverrides {
        radius: given_opt!(ex, a, radius),
        radius_scale: given!(ex, a, radius_scale),
        radius_by: given_opt!(ex, a, radius_by),
        radius_range: given_opt!(ex, a, radius_range),
        color_by: given_opt!(ex, a, color_by),
        colormap: given!(ex, a, colormap),
        color_range: given_opt!(ex, a, color_range),
        color: given_opt!(ex, a, color),
        types: given_opt!(ex, a, types),
        opacity_by: given_opt!(ex, a, opacity_by),
        opacity_range: given_opt!(ex, a, opacity_range),
        opacity_tf: given!(ex, a, opacity_tf),
        emission_by: given_opt!(ex, a, emission_by),
        emission_range: given_opt!(ex, a, emission_range),
        sample: given!(ex, a, sample).map(|list| {
            let mut list = list;
            list.iter_mut().for_each(|s| s.outside = a.sample_outside);
            list
        }),
    }
}

/// The shading flags of `render` and `bench`.
pub fn shading(a: &ShadingArgs, ex: &Explicit, o: &mut Overrides) {
    o.renderer = given_opt!(ex, a, renderer).map(Into::into);
    o.spp = given_opt!(ex, a, spp);
    o.time_limit = given_opt!(ex, a, time_limit);
    o.seed = given!(ex, a, seed);
    o.max_depth = given!(ex, a, max_depth);
    o.material = given!(ex, a, material, Into::into);
    o.roughness = given!(ex, a, roughness);
    o.emission = given!(ex, a, emission);
    o.lights = ex.has("light").then(|| a.light.clone());
    o.ao_samples = given!(ex, a, ao_samples);
    o.ao_distance = given_opt!(ex, a, ao_distance);
    o.opacity = given!(ex, a, opacity);
    o.transparency = given!(ex, a, transparency, Into::into);
}

/// The context flags (`--mesh`, `--clip`, `--clip-shadows`).
pub fn context(a: &ContextArgs, ex: &Explicit, o: &mut Overrides) {
    o.meshes = ex.has("meshes").then(|| a.meshes.clone());
    o.clips = ex.has("clips").then(|| a.clips.clone());
    o.clip_secondary = given_opt!(ex, a, clip_shadows);
}

/// Which flags count as given for `input`: all of them for a data file, the typed ones for a
/// scene file.
pub fn given(input: &str, typed: &Explicit) -> Explicit {
    if gtubes_request::is_scene(input) {
        typed.clone()
    } else {
        Explicit::all()
    }
}

/// The request for `input` (a data file, a scene file or `demo`) with the overrides applied;
/// the notes of the merge are printed.
pub fn open(input: &str, o: &Overrides) -> Result<Request> {
    let mut req = Request::open(input)?;
    req.apply(o);
    o.volume.apply(&mut req.volume)?;
    for n in req.notes.iter().filter(|_| !crate::dist::quiet()) {
        eprintln!("gtubes: note: {n}");
    }
    Ok(req)
}
