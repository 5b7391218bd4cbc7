//! `gtubes-request`: the scene description, and the one path from it to what a renderer takes.
//!
//! A [`Request`] says what to show and how: the data files with their transforms, radius rules,
//! SWC type selection, colour and opacity rules, materials and emission ([`DataSpec`],
//! [`StyleSpec`]); the camera ([`CameraRequest`]: explicit pose, preset, orbit, elevation, fit to
//! the bounds); lights and render settings ([`RenderRequest`]). Two front ends produce it: the
//! command line (`crates/cli`, through [`Overrides`]) and the TOML scene file
//! ([`Request::from_scene_file`]); the Python binding will be a third. Then
//!
//! - [`Request::load`] turns the data into one validated [`TubeSet`],
//! - [`CameraRequest::camera`] resolves the camera against the scene's bounds,
//! - [`Request::widen`] applies `--min-pixel-width` for that camera ([`thin`]),
//! - [`Request::settings`] gives the [`RenderSettings`] for that camera.
//!
//! Every value is checked where it enters (the value parsers of [`value`], the scene file's
//! typed keys), and errors are typed ([`RequestError`]) and name the file, line and key or the
//! flag. This crate knows no command-line parser and prints nothing: notes and slow stages go
//! to a [`Report`].
//!
//! ```
//! use gtubes_request::{Quiet, Request};
//! let req = Request::for_input("demo");
//! let tubes = req.load(&Quiet).unwrap().tubes;
//! let bounds = gtubes_scene::Scene::build(&tubes).bounds();
//! let cam = req.camera.camera(&tubes, bounds).unwrap();
//! let settings = req.settings(&cam).unwrap();
//! // The demo is shown with scivis (16 samples per pixel); files with the ray caster.
//! assert_eq!(settings.spp, 16);
//! ```

pub mod camera;
pub mod context;
pub mod info;
pub mod layout;
mod merge;
pub mod prebuilt;
pub mod sample;
pub mod scenefile;
mod settings;
pub mod style;
pub mod thin;
pub mod value;
pub mod volume;

use std::path::PathBuf;

pub use camera::{CameraPreset, CameraRequest, NEAR_FRACTION};
pub use gtubes_render::{RenderSettings, RendererKind, Transparency};
pub use gtubes_tubes::TubeSet;
pub use scenefile::is_scene;
pub use settings::{check_used, default_spp, RENDERER_ONLY};
pub use value::LightSpec;

/// The input name that selects the built-in demo neuron instead of a file.
pub const DEMO: &str = "demo";

/// Why a request cannot be turned into tubes, a camera or settings.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RequestError {
    /// A scene file is unreadable, malformed or holds a bad value.
    #[error("{}", scenefile::describe_loc(path, *loc, key.as_deref(), message))]
    SceneFile {
        /// The scene file.
        path: PathBuf,
        /// Line and column (1-based) of the offending key or value, where known.
        loc: Option<(usize, usize)>,
        /// The dotted key there (`render.spp`, `data[2].radius`), where known.
        key: Option<String>,
        /// What is wrong.
        message: String,
    },
    /// A data file cannot be read or parsed (the error names the file and line or offset).
    #[error(transparent)]
    Format(#[from] gtubes_formats::FormatError),
    /// A style rule does not fit the data (the message names the flag).
    #[error(transparent)]
    Style(#[from] gtubes_style::StyleError),
    /// The styled or merged tubes are invalid.
    #[error("{what}")]
    Tubes {
        /// Which tube set (`styled tube set`, `scene.toml: merged tube set`).
        what: String,
        /// The problem.
        #[source]
        source: gtubes_tubes::TubeError,
    },
    /// The camera is unusable.
    #[error("invalid camera")]
    Camera(#[source] gtubes_render::CameraError),
    /// A value or a combination of values cannot be used; the message names the flag or key.
    #[error("{0}")]
    Invalid(String),
    /// An error in one data file of a scene file, with the file named.
    #[error("{label}")]
    InData {
        /// `scene.toml: data[2] (neuron.swc)`.
        label: String,
        /// The error.
        #[source]
        source: Box<RequestError>,
    },
}

impl From<gtubes_tubes::TubeError> for RequestError {
    fn from(source: gtubes_tubes::TubeError) -> RequestError {
        RequestError::Tubes {
            what: "styled tube set".into(),
            source,
        }
    }
}

/// Where the library reports what the user should see: notes about defaults, the loaders'
/// warnings, and slow stages (a spinner in the command line, the window title in a viewer).
pub trait Report {
    /// Ends the stage when dropped.
    type Stage;
    /// A slow stage starts (`loading FILE (12.3 MB)`).
    fn stage(&self, message: String) -> Self::Stage;
    /// A note about a default or an unused setting.
    fn note(&self, message: &str);
    /// A loader's warning about the input.
    fn warning(&self, message: &str);
}

/// A [`Report`] that drops everything.
pub struct Quiet;

impl Report for Quiet {
    type Stage = ();
    fn stage(&self, _: String) {}
    fn note(&self, _: &str) {}
    fn warning(&self, _: &str) {}
}

/// The material kinds of the path tracer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MaterialKind {
    /// Lambertian.
    #[default]
    Diffuse,
    /// GGX conductor tinted by the tube colour.
    Metal,
    /// Diffuse base under a glossy dielectric coat.
    Plastic,
    /// Smooth glass (IOR 1.5) tinted by the tube colour.
    Glass,
    /// Emits `emission` x the tube colour.
    Emissive,
}

/// One complete material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialSpec {
    /// Kind.
    pub kind: MaterialKind,
    /// Roughness of metal and plastic, in [0, 1].
    pub roughness: f32,
    /// Radiance scale of an emissive material, >= 0.
    pub emission: f32,
}

impl Default for MaterialSpec {
    /// Diffuse, roughness 0.3, emission 1.
    fn default() -> MaterialSpec {
        MaterialSpec {
            kind: MaterialKind::Diffuse,
            roughness: 0.3,
            emission: 1.0,
        }
    }
}

impl MaterialSpec {
    /// The path tracer's material.
    pub fn material(&self) -> gtubes_render::Material {
        use gtubes_render::Material;
        match self.kind {
            MaterialKind::Diffuse => Material::Diffuse,
            MaterialKind::Metal => Material::Metal {
                roughness: self.roughness,
            },
            MaterialKind::Plastic => Material::Plastic {
                roughness: self.roughness,
            },
            MaterialKind::Glass => Material::Glass,
            MaterialKind::Emissive => Material::Emissive {
                strength: self.emission,
            },
        }
    }
}

/// The material of one data file as a scene file gives it: a kind, and the keys it sets (the
/// others come from [`RenderRequest::material`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FileMaterial {
    /// Kind.
    pub kind: MaterialKind,
    /// Roughness in [0, 1], if given.
    pub roughness: Option<f32>,
    /// Emission >= 0, if given.
    pub emission: Option<f32>,
    /// The file's colour (linear RGB in [0, 1]) unless a colour rule is given; not part of the
    /// material.
    pub color: Option<[f32; 3]>,
}

/// Renderer names as the flags and the scene file spell them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Renderer {
    /// Primary rays, eye-light shading.
    #[default]
    Raycast,
    /// Lights with shadows, ambient occlusion, Blinn-Phong.
    Scivis,
    /// Path tracer.
    Pathtracer,
}

impl Renderer {
    /// The library's renderer.
    pub fn kind(self) -> RendererKind {
        match self {
            Renderer::Raycast => RendererKind::Raycast,
            Renderer::Scivis => RendererKind::Scivis,
            Renderer::Pathtracer => RendererKind::PathTracer,
        }
    }

    /// The name as `--renderer` and the scene file spell it.
    pub fn name(self) -> &'static str {
        match self {
            Renderer::Raycast => "raycast",
            Renderer::Scivis => "scivis",
            Renderer::Pathtracer => "pathtracer",
        }
    }
}

/// Transparency modes as the flags and the scene file spell them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransparencyMode {
    /// Exact compositing where anything is transparent.
    #[default]
    Auto,
    /// Always the exact sweep.
    Exact,
    /// The paper's CSG traversal (reference).
    Csg,
    /// Everything opaque.
    Off,
}

impl TransparencyMode {
    /// The library's mode.
    pub fn mode(self) -> Transparency {
        match self {
            TransparencyMode::Auto => Transparency::Auto,
            TransparencyMode::Exact => Transparency::Exact,
            TransparencyMode::Csg => Transparency::Csg,
            TransparencyMode::Off => Transparency::Off,
        }
    }
}

/// Tone curves of the PNG.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToneCurve {
    /// ACES for the path tracer, clamp for the others.
    #[default]
    Auto,
    /// Clip at 1.
    Clamp,
    /// ACES filmic curve.
    Aces,
}

/// How one data file becomes tubes: radius and colour rules, opacity, emission, selection.
/// Every value was checked where it entered (finite, positive, ranges with MIN < MAX, a valid
/// transfer function); what depends on the data (attribute names, type names) is checked by
/// [`style::apply`].
#[derive(Clone, Debug, PartialEq)]
pub struct StyleSpec {
    /// Every point gets this radius (> 0).
    pub radius: Option<f32>,
    /// Every radius times this (> 0), after `radius` / `radius_by`.
    pub radius_scale: f32,
    /// Radius from an attribute, mapped linearly onto `radius_range`.
    pub radius_by: Option<String>,
    /// Radii for the smallest and largest value of `radius_by`.
    pub radius_range: Option<[f32; 2]>,
    /// Colour source: an attribute, `direction`, `type` or `line`.
    pub color_by: Option<String>,
    /// Colour map name for scalar sources.
    pub colormap: String,
    /// Attribute values at the ends of the colour map.
    pub color_range: Option<[f32; 2]>,
    /// One colour for everything (linear RGB in [0, 1]).
    pub color: Option<[f32; 3]>,
    /// SWC types to keep, in the `--types` form (`axon,dendrite,7`).
    pub types: Option<String>,
    /// Opacity from an attribute through `opacity_tf`.
    pub opacity_by: Option<String>,
    /// Attribute values mapped to 0 and 1 of `opacity_tf`.
    pub opacity_range: Option<[f32; 2]>,
    /// Transfer function `X:A,...` (valid).
    pub opacity_tf: String,
    /// Emission strength from an attribute (emissive material only).
    pub emission_by: Option<String>,
    /// Attribute values that emit nothing and full strength.
    pub emission_range: Option<[f32; 2]>,
    /// Volumes sampled onto the points as attributes before the rules above ([`sample`]).
    pub sample: Vec<sample::SampleSpec>,
}

impl Default for StyleSpec {
    /// The data as loaded: radius scale 1, viridis, the transfer function `0:0.05,1:1`.
    fn default() -> StyleSpec {
        StyleSpec {
            radius: None,
            radius_scale: 1.0,
            radius_by: None,
            radius_range: None,
            color_by: None,
            colormap: "viridis".into(),
            color_range: None,
            color: None,
            types: None,
            opacity_by: None,
            opacity_range: None,
            opacity_tf: "0:0.05,1:1".into(),
            emission_by: None,
            emission_range: None,
            sample: Vec::new(),
        }
    }
}

impl StyleSpec {
    /// True when a rule changes the loaded tubes (radius, colour, opacity, emission or type
    /// selection), so they must be styled rather than passed through.
    pub fn changes_anything(&self) -> bool {
        self.radius.is_some()
            || self.radius_by.is_some()
            || self.radius_scale != 1.0
            || self.color_by.is_some()
            || self.color.is_some()
            || self.types.is_some()
            || self.opacity_by.is_some()
            || self.emission_by.is_some()
    }
}

/// `p' = R (s p) + t`, radii times `s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Uniform scale (> 0).
    pub scale: f64,
    /// Rotation matrix (row-major), applied after the scale.
    pub rotate: Option<[[f64; 3]; 3]>,
    /// Translation, applied last.
    pub translate: [f64; 3],
}

impl Default for Transform {
    fn default() -> Transform {
        Transform {
            scale: 1.0,
            rotate: None,
            translate: [0.0; 3],
        }
    }
}

impl Transform {
    /// Whether it changes nothing.
    pub fn is_identity(&self) -> bool {
        *self == Transform::default()
    }
}

/// One data file and how it becomes tubes.
#[derive(Clone, Debug, PartialEq)]
pub struct DataSpec {
    /// Path to load, or [`DEMO`].
    pub input: String,
    /// `data[K] (NAME)` in a scene file, for messages.
    pub label: String,
    /// Placement in the scene.
    pub transform: Transform,
    /// Radius, colour, opacity and selection rules.
    pub style: StyleSpec,
    /// This file's material; `None`: [`RenderRequest::material`].
    pub material: Option<FileMaterial>,
    /// Opacity of the file in [0, 1], times its `opacity_by` rule.
    pub opacity: f32,
}

impl DataSpec {
    /// `input` with no style, transform or material.
    pub fn new(input: &str) -> DataSpec {
        DataSpec {
            input: input.to_string(),
            label: input.to_string(),
            transform: Transform::default(),
            style: StyleSpec::default(),
            material: None,
            opacity: 1.0,
        }
    }

    /// Whether the file loads as it is styled, with nothing a scene adds.
    fn is_plain(&self) -> bool {
        self.transform.is_identity() && self.material.is_none() && self.opacity == 1.0
    }
}

/// Renderer, samples, lights, material and image settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderRequest {
    /// Renderer.
    pub renderer: Renderer,
    /// Samples per pixel (1..=1e6); `None`: [`default_spp`] (4 for the ray caster, 16 for
    /// scivis, 64 for the path tracer).
    pub spp: Option<u32>,
    /// Seconds after which no new frame starts (> 0).
    pub time_limit: Option<f64>,
    /// Seed of the per-pixel random numbers.
    pub seed: u64,
    /// Most bounces of a path (1..=100000).
    pub max_depth: u32,
    /// The material of every file that has none of its own.
    pub material: MaterialSpec,
    /// Lights; empty: a key light from the camera's upper left plus ambient light.
    pub lights: Vec<LightSpec>,
    /// Ambient-occlusion rays per sample (0..=4096).
    pub ao_samples: u32,
    /// Length of ambient-occlusion rays (> 0); `None`: a tenth of the scene diagonal.
    pub ao_distance: Option<f32>,
    /// Opacity of every tube in [0, 1], times the per-point opacity.
    pub opacity: f32,
    /// How transparency is rendered.
    pub transparency: TransparencyMode,
    /// Exposure in stops (finite).
    pub exposure: f32,
    /// Tone curve.
    pub tonemap: ToneCurve,
    /// Background colour, linear RGB.
    pub background: [f32; 3],
    /// Minimum projected width of every tube in pixels (0: off); see [`thin`].
    pub min_pixel_width: f32,
}

impl Default for RenderRequest {
    fn default() -> RenderRequest {
        RenderRequest {
            renderer: Renderer::Raycast,
            spp: None,
            time_limit: None,
            seed: 0,
            max_depth: 16,
            material: MaterialSpec::default(),
            lights: Vec::new(),
            ao_samples: 1,
            ao_distance: None,
            opacity: 1.0,
            transparency: TransparencyMode::Auto,
            exposure: 0.0,
            tonemap: ToneCurve::Auto,
            background: [0.0; 3],
            min_pixel_width: 0.0,
        }
    }
}

/// A whole request: what to load and how, the camera, the render settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Request {
    /// The scene file it was read from, if any (names it in messages).
    pub scene_file: Option<PathBuf>,
    /// The data files, in order (at least one).
    pub data: Vec<DataSpec>,
    /// The camera.
    pub camera: CameraRequest,
    /// Renderer and image settings.
    pub render: RenderRequest,
    /// Context meshes and clips beside the tubes ([`context`]); empty: the tube scene alone.
    pub context: context::ContextSpec,
    /// Notes made while the request was put together (values of a scene file that a typed
    /// flag made unusable and that were dropped); the front end shows them.
    pub notes: Vec<String>,
    /// A volume beside the tubes, with its slices ([`volume`]).
    pub volume: Option<volume::VolumeRequest>,
    /// Memory layout of the tube scene ([`layout`]).
    pub layout: layout::Layout,
}

/// Values typed on a front end that replace a scene file's (each `Some` was given). A
/// command line for a plain data file gives every value it has.
#[derive(Clone, Debug, Default, PartialEq)]
#[allow(missing_docs)]
pub struct Overrides {
    pub size: Option<(u32, u32)>,
    pub camera_pos: Option<[f64; 3]>,
    pub camera_target: Option<[f64; 3]>,
    pub camera_up: Option<[f64; 3]>,
    pub fovy: Option<f64>,
    pub view: Option<value::ViewDir>,
    pub camera_preset: Option<CameraPreset>,
    pub orbit: Option<f64>,
    pub elevation: Option<f64>,
    pub min_pixel_width: Option<f32>,
    pub renderer: Option<Renderer>,
    pub spp: Option<u32>,
    pub time_limit: Option<f64>,
    pub seed: Option<u64>,
    pub max_depth: Option<u32>,
    pub material: Option<MaterialKind>,
    pub roughness: Option<f32>,
    pub emission: Option<f32>,
    pub lights: Option<Vec<LightSpec>>,
    pub ao_samples: Option<u32>,
    pub ao_distance: Option<f32>,
    pub opacity: Option<f32>,
    pub transparency: Option<TransparencyMode>,
    pub exposure: Option<f32>,
    pub tonemap: Option<ToneCurve>,
    pub background: Option<[f32; 3]>,
    pub style: StyleOverrides,
    /// `--mesh`: replaces the scene file's `[[mesh]]` tables.
    pub meshes: Option<Vec<context::MeshSpec>>,
    /// `--clip`: replaces the scene file's `[[clip]]` tables.
    pub clips: Option<Vec<gtubes_world::Clip>>,
    /// `--clip-shadows`.
    pub clip_secondary: Option<gtubes_world::SecondaryRays>,
    /// Applied by [`volume::VolumeOverrides::apply`] (it can fail: a slice with no volume).
    pub volume: volume::VolumeOverrides,
    pub layout: Option<layout::Layout>,
}

/// Style values typed on a front end; they replace the key of the same name in every data file.
#[derive(Clone, Debug, Default, PartialEq)]
#[allow(missing_docs)]
pub struct StyleOverrides {
    pub radius: Option<f32>,
    pub radius_scale: Option<f32>,
    pub radius_by: Option<String>,
    pub radius_range: Option<[f32; 2]>,
    pub color_by: Option<String>,
    pub colormap: Option<String>,
    pub color_range: Option<[f32; 2]>,
    pub color: Option<[f32; 3]>,
    pub types: Option<String>,
    pub opacity_by: Option<String>,
    pub opacity_range: Option<[f32; 2]>,
    pub opacity_tf: Option<String>,
    pub emission_by: Option<String>,
    pub emission_range: Option<[f32; 2]>,
    pub sample: Option<Vec<sample::SampleSpec>>,
}

impl StyleOverrides {
    /// Applies the typed values to `s`; a typed radius or colour replaces the file's rule of the
    /// same kind.
    pub fn apply(&self, s: &mut StyleSpec) {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = &self.$f { s.$f = v.clone(); } )* };
        }
        macro_rules! set_opt {
            ($($f:ident),*) => { $( if self.$f.is_some() { s.$f = self.$f.clone(); } )* };
        }
        set!(radius_scale, colormap, opacity_tf, sample);
        set_opt!(
            radius,
            radius_by,
            radius_range,
            color_by,
            color_range,
            color,
            types,
            opacity_by,
            opacity_range,
            emission_by,
            emission_range
        );
        if self.radius.is_some() {
            s.radius_by = None;
        }
        if self.radius_by.is_some() && self.radius.is_none() {
            s.radius = None;
        }
        if self.color.is_some() && self.color_by.is_none() {
            s.color_by = None;
        }
    }
}

/// Loaded tubes with the time the load took.
pub struct Loaded {
    /// The validated tube set.
    pub tubes: TubeSet,
    /// Seconds spent loading and styling.
    pub load_s: f64,
}

impl Request {
    /// One data file (or [`DEMO`]) with every default. The demo is what a newcomer sees
    /// first, so it renders with scivis (ambient occlusion and the default key light) unless a
    /// renderer is given; files render with the ray caster.
    pub fn for_input(input: &str) -> Request {
        let mut render = RenderRequest::default();
        if input == DEMO {
            render.renderer = Renderer::Scivis;
        }
        Request {
            scene_file: None,
            data: vec![DataSpec::new(input)],
            camera: CameraRequest::default(),
            render,
            context: context::ContextSpec::default(),
            notes: Vec::new(),
            volume: None,
            layout: layout::Layout::default(),
        }
    }

    /// Widens `tubes` for [`RenderRequest::min_pixel_width`] seen by `cam` (nothing when it is
    /// 0); returns how many radii grew. Call it after the camera is resolved, before the scene
    /// is built.
    pub fn widen(
        &self,
        tubes: &mut TubeSet,
        cam: &gtubes_render::Camera,
    ) -> Result<usize, RequestError> {
        Ok(thin::min_pixel_width(
            tubes,
            cam,
            self.render.min_pixel_width,
        )?)
    }

    /// A scene file when `input` ends in `.toml`, else [`Request::for_input`].
    pub fn open(input: &str) -> Result<Request, RequestError> {
        if is_scene(input) {
            Request::from_scene_file(std::path::Path::new(input))
        } else {
            Ok(Request::for_input(input))
        }
    }

    /// Replaces values with the typed ones. For a scene file, a typed material key replaces it
    /// in every file, and what a typed renderer cannot use (materials outside the path tracer,
    /// lights in the ray caster) is dropped with a note in [`Request::notes`].
    pub fn apply(&mut self, o: &Overrides) {
        macro_rules! set {
            ($dst:expr, $src:expr) => {
                if let Some(v) = &$src {
                    $dst = v.clone();
                }
            };
        }
        set!(self.layout, o.layout);
        set!(self.context.meshes, o.meshes);
        set!(self.context.clips, o.clips);
        set!(self.context.secondary, o.clip_secondary);
        let c = &mut self.camera;
        set!(c.size, o.size);
        if o.camera_pos.is_some() {
            c.pos = o.camera_pos;
        }
        if o.camera_target.is_some() {
            c.target = o.camera_target;
        }
        if o.camera_up.is_some() {
            c.up = o.camera_up;
        }
        set!(c.fovy, o.fovy);
        if let Some(v) = o.view {
            c.set_view(v);
        }
        set!(c.preset, o.camera_preset);
        set!(c.orbit, o.orbit);
        set!(c.elevation, o.elevation);
        let r = &mut self.render;
        set!(r.min_pixel_width, o.min_pixel_width);
        set!(r.renderer, o.renderer);
        if o.spp.is_some() {
            r.spp = o.spp;
        }
        if o.time_limit.is_some() {
            r.time_limit = o.time_limit;
        }
        set!(r.seed, o.seed);
        set!(r.max_depth, o.max_depth);
        set!(r.material.kind, o.material);
        set!(r.material.roughness, o.roughness);
        set!(r.material.emission, o.emission);
        set!(r.lights, o.lights);
        set!(r.ao_samples, o.ao_samples);
        if o.ao_distance.is_some() {
            r.ao_distance = o.ao_distance;
        }
        set!(r.opacity, o.opacity);
        set!(r.transparency, o.transparency);
        set!(r.exposure, o.exposure);
        set!(r.tonemap, o.tonemap);
        set!(r.background, o.background);
        for d in &mut self.data {
            o.style.apply(&mut d.style);
            if let Some(m) = &mut d.material {
                set!(m.kind, o.material);
                if o.roughness.is_some() {
                    m.roughness = o.roughness;
                }
                if o.emission.is_some() {
                    m.emission = o.emission;
                }
            }
        }
        let Some(path) = &self.scene_file else {
            return;
        };
        // A file written for the path tracer still renders with another renderer from the
        // command line: its materials and (for raycast) its lights are dropped, not errors.
        let r = &mut self.render;
        if r.renderer != Renderer::Pathtracer
            && o.material.is_none()
            && (r.material.kind != MaterialKind::Diffuse
                || self
                    .data
                    .iter()
                    .any(|d| d.material.is_some_and(|m| m.kind != MaterialKind::Diffuse)))
        {
            self.notes.push(format!(
                "{}: materials are used by the path tracer only",
                path.display()
            ));
            r.material.kind = MaterialKind::Diffuse;
            for d in &mut self.data {
                if let Some(m) = &mut d.material {
                    m.kind = MaterialKind::Diffuse;
                }
            }
        }
        if r.renderer == Renderer::Raycast && !r.lights.is_empty() && o.lights.is_none() {
            self.notes.push(format!(
                "{}: the ray caster uses an eye light; the scene's lights are unused",
                path.display()
            ));
            r.lights.clear();
        }
        // The same for the renderer-only numbers (ambient occlusion, path depth): a note.
        let d = RenderRequest::default();
        let file_values = [
            (
                "ao_samples",
                r.ao_samples != d.ao_samples && o.ao_samples.is_none(),
            ),
            (
                "ao_distance",
                r.ao_distance.is_some() && o.ao_distance.is_none(),
            ),
            (
                "max_depth",
                r.max_depth != d.max_depth && o.max_depth.is_none(),
            ),
        ];
        for (key, set) in file_values {
            let readers = settings::RENDERER_ONLY.iter().find(|(k, _)| *k == key);
            if set && readers.is_some_and(|(_, rs)| !rs.contains(&r.renderer)) {
                self.notes.push(format!(
                    "{}: `{key}` is unused by the {} renderer",
                    path.display(),
                    r.renderer.name()
                ));
            }
        }
    }

    /// The one data file of this request mapped and checked in place
    /// (`gtubes_formats::MappedNative`), when loading it would give its arrays unchanged: one
    /// `.gtubes` file, no scene file, no transform, material or opacity, no style rule and no
    /// sample, and no radius array taking the place of default radii. `Ok(None)` otherwise
    /// (and for a file that cannot be mapped): the caller then loads. The loader's warnings
    /// and notes go to `report`; a damaged file is the loader's error.
    pub fn open_mapped(
        &self,
        report: &impl Report,
    ) -> Result<Option<gtubes_formats::MappedNative>, RequestError> {
        let Some(path) = self.plain_input() else {
            return Ok(None);
        };
        let one = &self.data[0];
        let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let stage = report.stage(format!(
            "checking {} ({:.1} MB, mapped)",
            one.input,
            size as f64 / 1e6
        ));
        let Some(m) = gtubes_formats::MappedNative::open(path)? else {
            return Ok(None);
        };
        drop(stage);
        // `style::apply` takes a per-point `*radius*` array as the radii of a file without.
        let radius_array = m.radius_is_default()
            && m.attributes().iter().any(|a| {
                a.per == gtubes_formats::Per::Point
                    && gtubes_formats::names_a_radius(a.name, a.components)
            });
        if radius_array {
            return Ok(None);
        }
        for w in m.warnings() {
            report.warning(w);
        }
        if m.radius_is_default() && m.points() > 0 {
            report.note(&format!(
                "the input has no radii; using {} (set --radius R or --radius-by ATTR)",
                m.spheres()[0].radius
            ));
        }
        Ok(Some(m))
    }

    /// The one data file of this request opened for conversion in pieces
    /// (`gtubes_formats::StreamedInput`: a `.tubes`, `.tck`, `.trk`, `.trx`, `.vtk`, `.swc` or
    /// `.txt`), with the style rules it
    /// takes along, when the request asks of it no more than constant rules (`--radius`,
    /// `--radius-scale`, `--color`): one file, no scene file, no transform, material or
    /// opacity, no rule that needs the whole file (`--radius-by`, `--color-by`, `--types`,
    /// `--opacity-by`, `--emission-by`) and no sample. `Ok(None)` otherwise: the caller then
    /// loads.
    pub fn open_streamed(
        &self,
    ) -> Result<Option<(gtubes_formats::StreamedInput, gtubes_formats::PointRule)>, RequestError>
    {
        let one = match &self.data[..] {
            [one] if self.scene_file.is_none() && one.is_plain() && one.input != DEMO => one,
            _ => return Ok(None),
        };
        let s = &one.style;
        if s.radius_by.is_some()
            || s.color_by.is_some()
            || s.types.is_some()
            || s.opacity_by.is_some()
            || s.emission_by.is_some()
            || !s.sample.is_empty()
        {
            return Ok(None);
        }
        let Some(input) = gtubes_formats::StreamedInput::open(std::path::Path::new(&one.input))?
        else {
            return Ok(None);
        };
        let rule = gtubes_formats::PointRule {
            radius: s.radius,
            radius_scale: s.radius_scale,
            color: s.color,
        };
        Ok(Some((input, rule)))
    }

    /// The one data file of this request when loading it gives its arrays unchanged (one file,
    /// no scene file, no transform, material or per-file opacity, no style rule, no sample,
    /// not the demo): what [`Request::open_mapped`] maps and what a data-parallel rank may
    /// read in parts (`gtubes_formats::NativeIndex`). `None` otherwise.
    pub fn plain_input(&self) -> Option<&std::path::Path> {
        let one = match &self.data[..] {
            [one] if self.scene_file.is_none() && one.is_plain() => one,
            _ => return None,
        };
        if one.style.changes_anything() || !one.style.sample.is_empty() || one.input == DEMO {
            return None;
        }
        Some(std::path::Path::new(&one.input))
    }

    /// Loads, styles, transforms and merges the data files into one validated tube set.
    pub fn load(&self, report: &impl Report) -> Result<Loaded, RequestError> {
        self.load_with(report, |_, f| {
            sample::load_sampled(&f.input, &f.style, report)
        })
    }

    /// [`Request::load`] for data a front end already holds in memory (the Python binding's
    /// numpy arrays): `given[k]` is data file `k` as loaded, unstyled; `DataSpec::input` only
    /// names it in messages. The same styling, transforms and merge as files get.
    pub fn load_given(
        &self,
        given: Vec<gtubes_formats::Loaded>,
        report: &impl Report,
    ) -> Result<Loaded, RequestError> {
        if given.len() != self.data.len() {
            return Err(RequestError::Invalid(format!(
                "{} tube sets given for {} data entries",
                given.len(),
                self.data.len()
            )));
        }
        let mut given: Vec<Option<gtubes_formats::Loaded>> = given.into_iter().map(Some).collect();
        self.load_with(report, |k, f| {
            let mut l = given[k].take().expect("each data entry is loaded once");
            sample::add_samples(&mut l, &f.style.sample, report)?;
            Ok(l)
        })
    }

    /// Loads with `raw(k, data[k])` giving each data file unstyled.
    fn load_with(
        &self,
        report: &impl Report,
        mut raw: impl FnMut(usize, &DataSpec) -> Result<gtubes_formats::Loaded, RequestError>,
    ) -> Result<Loaded, RequestError> {
        let t0 = std::time::Instant::now();
        let tubes = match &self.data[..] {
            [one] if self.scene_file.is_none() && one.is_plain() => {
                style::apply(raw(0, one)?, &one.style, report)?
            }
            _ => merge::merge(self, report, raw)?,
        };
        Ok(Loaded {
            tubes,
            load_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// The render settings for camera `cam` (default lights and the gradient sky's up axis
    /// follow the camera).
    pub fn settings(&self, cam: &gtubes_render::Camera) -> Result<RenderSettings, RequestError> {
        settings::settings(self, cam)
    }

    /// The materials in id order and the id of each data file (see [`merge`]): files whose
    /// materials agree share one, so a scene whose files agree has one material and no ids.
    fn material_slots(&self) -> (Vec<Option<FileMaterial>>, Vec<usize>) {
        let mut list: Vec<Option<FileMaterial>> = Vec::new();
        let of_file = self
            .data
            .iter()
            .map(|f| {
                let m = f.material.map(|m| FileMaterial { color: None, ..m });
                list.iter().position(|x| *x == m).unwrap_or_else(|| {
                    list.push(m);
                    list.len() - 1
                })
            })
            .collect();
        (list, of_file)
    }

    /// The complete materials in id order.
    pub fn materials(&self) -> Vec<MaterialSpec> {
        let base = self.render.material;
        self.material_slots()
            .0
            .iter()
            .map(|m| match m {
                None => base,
                Some(m) => MaterialSpec {
                    kind: m.kind,
                    roughness: m.roughness.unwrap_or(base.roughness),
                    emission: m.emission.unwrap_or(base.emission),
                },
            })
            .collect()
    }
}

/// Loads a file, or the demo, with no styling; reports the loader's warnings.
pub fn load_raw(input: &str, report: &impl Report) -> Result<gtubes_formats::Loaded, RequestError> {
    if input == DEMO {
        let (set, types) = gtubes_gen::demo_neuron_typed(7);
        let mut loaded = gtubes_formats::Loaded::from_tubes(set);
        loaded.point_type = types;
        return Ok(loaded);
    }
    let size = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    let stage = report.stage(format!("loading {input} ({:.1} MB)", size as f64 / 1e6));
    let loaded = gtubes_formats::load(std::path::Path::new(input))?;
    drop(stage);
    for w in &loaded.warnings {
        report.warning(&w.to_string());
    }
    Ok(loaded)
}

/// Runs the README's example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Request {
        let mut req = Request::for_input(DEMO);
        req.scene_file = Some(PathBuf::from("s.toml"));
        req.render.renderer = Renderer::Raycast; // a scene file's default
        let mut a = DataSpec::new(DEMO);
        a.style.radius_by = Some("fa".into());
        a.material = Some(FileMaterial {
            kind: MaterialKind::Plastic,
            roughness: Some(0.1),
            emission: None,
            color: None,
        });
        let mut b = DataSpec::new(DEMO);
        b.style.radius = Some(2.0);
        req.data = vec![a, b];
        req.render.lights = vec![LightSpec::GradientSky(1.0)];
        req
    }

    #[test]
    fn typed_values_replace_the_scene_files() {
        let mut req = scene();
        req.apply(&Overrides {
            renderer: Some(Renderer::Pathtracer),
            roughness: Some(0.5),
            style: StyleOverrides {
                radius: Some(3.0),
                ..StyleOverrides::default()
            },
            ..Overrides::default()
        });
        // A typed radius replaces every file's radius rule.
        for d in &req.data {
            assert_eq!(
                (d.style.radius, d.style.radius_by.as_deref()),
                (Some(3.0), None)
            );
        }
        // A typed roughness replaces the file's key; the file without a material takes the
        // request's, so there are two materials.
        let m = req.materials();
        assert_eq!(m.len(), 2);
        assert_eq!((m[0].kind, m[0].roughness), (MaterialKind::Plastic, 0.5));
        assert_eq!((m[1].kind, m[1].roughness), (MaterialKind::Diffuse, 0.5));
        assert!(req.notes.is_empty(), "{:?}", req.notes);
    }

    #[test]
    fn what_a_typed_renderer_cannot_use_is_dropped_with_a_note() {
        let mut req = scene();
        req.apply(&Overrides::default());
        assert_eq!(req.notes.len(), 2, "{:?}", req.notes);
        assert!(req.notes[0].contains("path tracer only"));
        assert!(req.render.lights.is_empty());
        assert!(req
            .materials()
            .iter()
            .all(|m| m.kind == MaterialKind::Diffuse));
        // Without a scene file nothing is dropped: the settings refuse instead.
        let mut one = Request::for_input(DEMO);
        one.render.material.kind = MaterialKind::Metal;
        one.apply(&Overrides::default());
        let cam = gtubes_render::Camera::fit(gtubes_math::Aabb::EMPTY, 4, 4, 40.0);
        let e = one.settings(&cam).unwrap_err().to_string();
        assert!(e.contains("--material needs --renderer pathtracer"), "{e}");
    }
}
