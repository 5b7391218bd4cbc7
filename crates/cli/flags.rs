//! Low-level arguments: what the user typed, parsed by clap and not yet checked against data.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::collections::HashSet;
use std::path::PathBuf;

/// Fast, exact ray tracing of generalized tubes (Han et al., EuroVis 2019).
#[derive(Parser, Debug)]
#[command(name = "gtubes", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render an image of INPUT (a file, or `demo` for the built-in neuron).
    Render(RenderArgs),
    /// Open INPUT in an interactive window: orbit (left drag), pan (right drag), zoom (wheel),
    /// fly (WASD/QE), R renderer, +/- radius, P screenshot, C print camera, Esc quit.
    View(ViewArgs),
    /// Print counts, bounds and memory of INPUT.
    Info(InfoArgs),
    /// Measure load, BVH build and frame times of INPUT.
    Bench(BenchArgs),
    /// Convert INPUT to OUTPUT (.gtubes, .swc, .vtk, .tubes, .trk, .tck or .trx, by extension), applying the
    /// style flags (radius rules, type selection) on the way.
    Convert(ConvertArgs),
    /// Tessellate INPUT into a triangle mesh (binary PLY or ASCII OBJ, by extension) with every
    /// vertex on the exact tube surface: what a VTK or ParaView pipeline would render, for
    /// Blender and ParaView users and for the paper's Table 3 comparison.
    Tessellate(TessellateArgs),
    /// Generate streamlines or pathlines through analytic flows (tornado, abc, double-gyre) or a
    /// dense DTI-like bundle, RK4-integrated, the radius encoding speed if asked.
    Generate(crate::cmd::generate::GenerateArgs),
    /// Place COUNT randomly chosen, randomly rotated copies of base neurons in a box (the
    /// paper's neuron assemblies).
    Assemble(crate::cmd::generate::AssembleArgs),
}

/// How opacity is rendered.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransparencyArg {
    /// Exact compositing where anything is transparent, plain first hit otherwise.
    #[default]
    Auto,
    /// Always the exact sweep with early termination (the default method).
    Exact,
    /// The paper's CSG traversal: every interval collected and sorted (reference, slower).
    Csg,
    /// Ignore opacity, draw everything opaque.
    Off,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Renderer {
    /// Primary rays, eye-light shading.
    Raycast,
    /// Lights with hard or soft shadows, ambient occlusion, Blinn-Phong (OSPRay's scivis).
    Scivis,
    /// Path tracer: next-event estimation, MIS, Russian roulette, materials.
    Pathtracer,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MaterialArg {
    /// Lambertian.
    Diffuse,
    /// GGX conductor tinted by the tube colour (--roughness).
    Metal,
    /// Diffuse base under a glossy dielectric coat (--roughness).
    Plastic,
    /// Smooth glass (IOR 1.5) tinted by the tube colour; tubes are solids.
    Glass,
    /// Emits --emission x the tube colour.
    Emissive,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TonemapArg {
    /// ACES for the path tracer, clamp for the others.
    Auto,
    /// Clip at 1.
    Clamp,
    /// ACES filmic curve (soft highlights).
    Aces,
}

/// Camera presets of the paper's evaluation.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraPreset {
    /// The fitted view: the bounding sphere just fills the field of view.
    #[default]
    Far,
    /// A close view into the densest part: looking at the centroid of the points from
    /// `NEAR_FRACTION` of the fitted distance.
    Near,
}

/// The argument ids (clap's, i.e. the field names) the user typed on the command line, so a
/// scene file's values apply only where no flag was given.
#[derive(Clone, Debug, Default)]
pub struct Explicit(HashSet<String>);

impl Explicit {
    /// The ids of `m` whose values came from the command line (not defaults).
    pub fn from_matches(m: Option<&clap::ArgMatches>) -> Explicit {
        let Some(m) = m else {
            return Explicit::default();
        };
        Explicit(
            m.ids()
                .filter(|id| {
                    m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
                })
                .map(|id| id.as_str().to_string())
                .collect(),
        )
    }

    /// Whether the flag with field name `id` was typed.
    pub fn has(&self, id: &str) -> bool {
        self.0.contains(id)
    }
}

/// A light as typed; the gradient sky's up axis is the camera's, known only later.
#[derive(Clone, Debug, PartialEq)]
pub enum LightArg {
    Light(gtubes_render::Light),
    GradientSky(f32),
}

/// How the image is shaded: renderer, samples, lights, material. Shared by `render` and `bench`.
#[derive(Args, Debug, Clone)]
pub struct ShadingArgs {
    /// Renderer.
    #[arg(long, value_enum, default_value_t = Renderer::Raycast)]
    pub renderer: Renderer,
    /// Samples per pixel: one-sample frames accumulated progressively (default: 16 for scivis,
    /// 64 for the path tracer; the ray caster takes one).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub spp: Option<u32>,
    /// Stop after the first whole frame that ends past SECONDS (prints the frames done).
    #[arg(long, value_name = "SECONDS", value_parser = parse_positive_f64)]
    pub time_limit: Option<f64>,
    /// Seed of the per-pixel random numbers: the same seed gives the same image on any number
    /// of threads.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Most bounces of a path tracer path (Russian roulette ends most paths sooner).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub max_depth: u32,
    /// Material of every tube (path tracer).
    #[arg(long, value_enum, default_value_t = MaterialArg::Diffuse)]
    pub material: MaterialArg,
    /// Roughness of metal and plastic, in [0, 1].
    #[arg(long, default_value_t = 0.3, value_parser = parse_unit)]
    pub roughness: f32,
    /// Radiance scale of --material emissive.
    #[arg(long, default_value_t = 1.0, value_parser = parse_non_negative)]
    pub emission: f32,
    /// A light; repeat for several (replaces the default key light + ambient). Forms:
    /// `dir:X,Y,Z[:E[:DEG]]` (travelling along X,Y,Z, irradiance E, angular radius DEG for soft
    /// shadows), `point:X,Y,Z:I`, `sphere:X,Y,Z:RADIUS:L`, `sky:uniform[:L]`,
    /// `sky:gradient[:SCALE]`, `ambient:L` (= sky:uniform:L). E, I and L are a number or R,G,B.
    #[arg(long, value_parser = parse_light, allow_hyphen_values = true, value_name = "SPEC")]
    pub light: Vec<LightArg>,
    /// Ambient-occlusion rays per pixel sample (scivis); 0 leaves ambient light unoccluded.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(0..=4096))]
    pub ao_samples: u32,
    /// Length of ambient-occlusion rays (default: a tenth of the scene diagonal).
    #[arg(long, value_parser = parse_positive)]
    pub ao_distance: Option<f32>,
    /// Opacity of every tube in [0, 1], multiplied into per-point opacity (--opacity-by, a
    /// scene file's `opacity`). Below 1 the tubes are composited through.
    #[arg(long, default_value_t = 1.0, value_parser = parse_unit)]
    pub opacity: f32,
    /// How transparency is rendered: `auto` (exact where anything is transparent), `exact`,
    /// `csg` (the paper's reference traversal) or `off` (everything opaque).
    #[arg(long, value_enum, default_value_t = TransparencyArg::Auto)]
    pub transparency: TransparencyArg,
    /// A scene file's materials, one per material id of its points, when its data files differ
    /// (flags already applied); empty: `material`, `roughness` and `emission` shade every tube.
    #[arg(skip)]
    pub file_materials: Vec<MaterialChoice>,
}

/// One material as the flags or a scene file's `material` key describe it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaterialChoice {
    pub kind: MaterialArg,
    pub roughness: f32,
    pub emission: f32,
}

impl MaterialChoice {
    /// The path tracer's material.
    pub fn material(&self) -> gtubes_render::Material {
        use gtubes_render::Material;
        match self.kind {
            MaterialArg::Diffuse => Material::Diffuse,
            MaterialArg::Metal => Material::Metal {
                roughness: self.roughness,
            },
            MaterialArg::Plastic => Material::Plastic {
                roughness: self.roughness,
            },
            MaterialArg::Glass => Material::Glass,
            MaterialArg::Emissive => Material::Emissive {
                strength: self.emission,
            },
        }
    }
}

/// Camera options shared by `render` and `bench`. Without them the view is fitted to the bounds.
#[derive(Args, Debug, Clone)]
pub struct CameraArgs {
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "1024x768", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Camera position X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_pos: Option<[f64; 3]>,
    /// Point the camera looks at, X,Y,Z (default: the centre of the bounds).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_target: Option<[f64; 3]>,
    /// Camera up vector X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,1,0")]
    pub camera_up: [f64; 3],
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 40.0)]
    pub fovy: f64,
    /// Direction from the scene centre to the eye for the fitted view, X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,0,1")]
    pub view: [f64; 3],
    /// View preset without --camera-pos: `far` (fitted to the bounds) or `near` (close to the
    /// centroid of the points, the densest part).
    #[arg(long, value_enum, default_value_t = CameraPreset::Far)]
    pub camera_preset: CameraPreset,
    /// Rotate the view about the up axis by DEG degrees (around the target).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_finite_f64)]
    pub orbit: f64,
    /// Raise the eye by DEG degrees towards the up axis (around the target; negative lowers).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_finite_f64)]
    pub elevation: f64,
    /// Print the resulting camera as --camera-pos/--camera-target/--camera-up/--fovy flags.
    #[arg(long)]
    pub print_camera: bool,
}

/// How data becomes tubes: radius and colour rules, type selection.
#[derive(Args, Debug, Clone, Default)]
pub struct StyleArgs {
    /// Give every point this radius (tractography and streamline files carry none).
    #[arg(long, value_parser = parse_positive)]
    pub radius: Option<f32>,
    /// Multiply every radius by this factor (after --radius / --radius-by).
    #[arg(long, default_value_t = 1.0, value_parser = parse_positive)]
    pub radius_scale: f32,
    /// Radius from an attribute, mapped linearly from its range onto --radius-range.
    #[arg(long, value_name = "ATTR")]
    pub radius_by: Option<String>,
    /// Radii for the smallest and largest value of --radius-by, MIN,MAX.
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX", allow_hyphen_values = true)]
    pub radius_range: Option<[f32; 2]>,
    /// Colour by an attribute (through --colormap), or `direction` (|dx|,|dy|,|dz| as RGB, the
    /// tractography convention), `type` (SWC type), `line` (one hue per line or tree).
    #[arg(long, value_name = "ATTR|direction|type|line")]
    pub color_by: Option<String>,
    /// Colour map for --color-by ATTR: viridis, magma, inferno, plasma, cividis, turbo,
    /// coolwarm (diverging), spectral, greys; NAME_r reverses.
    #[arg(long, default_value = "viridis")]
    pub colormap: String,
    /// Attribute values mapped to the ends of the colour map, MIN,MAX (default: the data range).
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX", allow_hyphen_values = true)]
    pub color_range: Option<[f32; 2]>,
    /// One colour for everything, R,G,B in [0, 1] (linear).
    #[arg(long, value_parser = parse_unit_rgb)]
    pub color: Option<[f32; 3]>,
    /// Keep only these SWC types: soma, axon, basal, apical, dendrite (basal + apical),
    /// undefined, or numbers, comma-separated.
    #[arg(long, value_name = "LIST")]
    pub types: Option<String>,
    /// Opacity from an attribute (per point or per line) through --opacity-tf.
    #[arg(long, value_name = "ATTR")]
    pub opacity_by: Option<String>,
    /// Attribute values mapped to 0 and 1 of --opacity-tf, MIN,MAX (default: the data range).
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX", allow_hyphen_values = true)]
    pub opacity_range: Option<[f32; 2]>,
    /// Transfer function of --opacity-by: X:ALPHA pairs, X the attribute scaled to [0, 1],
    /// increasing, e.g. `0:0.02,0.5:0.1,1:0.8`; linear in between, constant outside.
    #[arg(long, value_name = "X:A,...", default_value = "0:0.05,1:1", value_parser = parse_opacity_tf)]
    pub opacity_tf: String,
    /// Emission strength from an attribute (emissive material only): each point's emitted
    /// radiance is colour x --emission x the attribute scaled to [0, 1] over --emission-range.
    #[arg(long, value_name = "ATTR")]
    pub emission_by: Option<String>,
    /// Attribute values that emit nothing and full strength, MIN,MAX (default: the data range).
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX", allow_hyphen_values = true)]
    pub emission_range: Option<[f32; 2]>,
}

impl StyleArgs {
    /// True when any flag asks to change the loaded tubes (radius, colour or type selection), so
    /// the caller must style them instead of passing the file through.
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

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Input file (.swc, .trk, .tck, .trx, .vtk, .gtubes, .tubes, .txt), a scene file (.toml,
    /// see docs/scene-files.md; flags override it) or `demo`.
    pub input: String,
    /// Output image (.png).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    #[command(flatten)]
    pub shading: ShadingArgs,
    /// Exposure in stops (the PNG shows radiance x 2^EXPOSURE).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_finite)]
    pub exposure: f32,
    /// Tone curve of the PNG.
    #[arg(long, value_enum, default_value_t = TonemapArg::Auto)]
    pub tonemap: TonemapArg,
    /// Also write linear HDR radiance: .exr (OpenEXR, 32-bit float) or .npy (float32, H x W x 3).
    #[arg(long)]
    pub hdr: Option<PathBuf>,
    /// Also write the depth AOV: float32 .npy of shape (H, W), +inf where the ray misses.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Also write the first-hit normal AOV (world space, outward): float32 .npy (H, W, 3).
    #[arg(long)]
    pub normal: Option<PathBuf>,
    /// Also write the first-hit albedo AOV (base colour, linear): float32 .npy (H, W, 3).
    #[arg(long)]
    pub albedo: Option<PathBuf>,
    /// Write the exterior surfaces each primary ray crosses (entries plus exits of the union)
    /// as float32 (H, W) .npy.
    #[arg(long, value_name = "FILE.npy")]
    pub surface_count: Option<PathBuf>,
    /// Background colour R,G,B in [0, 1] (linear).
    #[arg(long, value_parser = parse_vec3, default_value = "0,0,0")]
    pub background: [f64; 3],
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Renderer at start (R cycles).
    #[arg(long, value_enum, default_value_t = Renderer::Raycast)]
    pub renderer: Renderer,
    /// Opacity of every tube at start (O / shift+O change it).
    #[arg(long, default_value_t = 1.0, value_parser = parse_unit)]
    pub opacity: f32,
    /// Transparency mode at start (T cycles): auto, exact, csg, off.
    #[arg(long, value_enum, default_value_t = TransparencyArg::Auto)]
    pub transparency: TransparencyArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

#[derive(Args, Debug, Clone)]
pub struct ConvertArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    /// Output file: .gtubes (native, memory-mappable), .swc, .vtk (legacy, for ParaView and
    /// vtkTubeFilter) or .tubes (the peer benchmarks' format).
    #[arg(
        required_unless_present = "output_flag",
        conflicts_with = "output_flag"
    )]
    pub output: Option<PathBuf>,
    /// The output file as an option, as `render`, `generate` and `tessellate` take it.
    #[arg(short = 'o', long = "output", value_name = "OUTPUT")]
    pub output_flag: Option<PathBuf>,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

impl ConvertArgs {
    /// The output path, given positionally or with `-o`.
    pub fn output_path(&self) -> &std::path::Path {
        self.output
            .as_deref()
            .or(self.output_flag.as_deref())
            .expect("clap requires one of the two")
    }
}

/// Tessellation presets (`gtubes-mesh` `Quality`).
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum QualityArg {
    /// The paper's Table 3 counts: 32 sides with caps (124 triangles per link), 16-stack
    /// spheres (960 triangles per point).
    Paper,
    /// VTK's tube filter at 12 sides: 24 triangles per link, no caps, no spheres.
    Vtk12,
}

/// How finely to tessellate: a preset, then the flags that override parts of it.
#[derive(Args, Debug, Clone)]
pub struct MeshQualityArgs {
    /// Tessellation preset.
    #[arg(long, value_enum, default_value_t = QualityArg::Paper)]
    pub quality: QualityArg,
    /// Sides of the tube cross-section (overrides the preset).
    #[arg(long, value_parser = clap::value_parser!(u32).range(3..=4096))]
    pub sides: Option<u32>,
    /// Latitude bands of each sphere (twice as many slices); 0: no spheres (overrides the
    /// preset).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=2048))]
    pub sphere_stacks: Option<u32>,
    /// Close each stump with a fan over each ring (overrides the preset).
    #[arg(long, overrides_with = "no_caps")]
    pub caps: bool,
    /// Leave each stump open at both ends (overrides the preset).
    #[arg(long, overrides_with = "caps")]
    pub no_caps: bool,
}

impl MeshQualityArgs {
    /// The flag ids, to reject them where they do nothing.
    pub const IDS: [&'static str; 5] = ["quality", "sides", "sphere_stacks", "caps", "no_caps"];

    /// The preset with the overrides applied, range-checked.
    pub fn quality(&self) -> Result<gtubes_mesh::Quality, String> {
        let base = match self.quality {
            QualityArg::Paper => gtubes_mesh::Quality::PAPER,
            QualityArg::Vtk12 => gtubes_mesh::Quality::VTK12,
        };
        let caps = if self.caps {
            true
        } else if self.no_caps {
            false
        } else {
            base.caps()
        };
        gtubes_mesh::Quality::new(
            self.sides.unwrap_or(base.sides()),
            self.sphere_stacks.unwrap_or(base.sphere_stacks()),
            caps,
        )
    }
}

#[derive(Args, Debug, Clone)]
pub struct TessellateArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    /// Output mesh: .ply (binary little-endian, positions, normals, sRGB colours) or .obj
    /// (ASCII, with vertex colours and normals).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub mesh: MeshQualityArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

#[derive(Args, Debug, Clone)]
pub struct InfoArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Worker threads for the BVH build (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Frames to time (after one warm-up frame); a scivis or path tracer frame is one sample
    /// per pixel, as in the paper's frames per second.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    #[command(flatten)]
    pub shading: ShadingArgs,
    /// Implementation variant of the paper's Table 1 (crates/variants): combined-onthefly
    /// (shipped), combined-onthefly-scalar, combined-precomputed, separate-onthefly or
    /// separate-precomputed. Times primary rays (depth + eye light) through the variants' ray
    /// caster; without it, the shipped scene through the shipped renderer.
    #[arg(long, value_parser = parse_variant)]
    pub variant: Option<gtubes_variants::Variant>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Bench the tessellated scene instead (triangles in the same BVH and ray caster, the same
    /// camera): the paper's Table 3 baseline. Takes --quality, --sides, --sphere-stacks, --caps.
    #[arg(long)]
    pub mesh: bool,
    #[command(flatten)]
    pub mesh_quality: MeshQualityArgs,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

fn parse_variant(s: &str) -> Result<gtubes_variants::Variant, String> {
    s.parse()
        .map_err(|e: gtubes_variants::VariantError| e.to_string())
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, got `{s}`"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{v}` is not a pixel count in `{s}`"))
    };
    let (w, h) = (p(w)?, p(h)?);
    if w == 0 || h == 0 || w > 65536 || h > 65536 {
        return Err(format!(
            "image size {w}x{h} must be between 1x1 and 65536x65536"
        ));
    }
    Ok((w, h))
}

fn parse_positive(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number")),
    }
}

fn parse_positive_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

fn parse_non_negative(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number >= 0")),
    }
}

fn parse_unit(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("`{s}` is not a number in [0, 1]")),
    }
}

fn parse_finite_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

fn parse_finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

/// A power: one number (grey) or R,G,B, every component finite and >= 0.
fn parse_power(s: &str, what: &str) -> Result<gtubes_math::Vec3, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{what} `{s}` is not a number or R,G,B"))?;
    if v.iter().any(|c| !c.is_finite() || *c < 0.0) {
        return Err(format!("{what} `{s}` must be finite and >= 0"));
    }
    match v[..] {
        [g] => Ok(gtubes_math::Vec3::splat(g)),
        [r, g, b] => Ok(gtubes_math::Vec3::new(r, g, b)),
        _ => Err(format!("{what} `{s}` is not a number or R,G,B")),
    }
}

pub(crate) fn parse_light(spec: &str) -> Result<LightArg, String> {
    use gtubes_math::Vec3;
    use gtubes_render::{light::cos_of_degrees, Light, Sky};
    let v3 = |t: &str| parse_vec3(t).map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
    let parts: Vec<&str> = spec.split(':').collect();
    let light = match parts[..] {
        ["dir", d, ref rest @ ..] if rest.len() <= 2 => {
            let d = v3(d)?;
            if d.length() == 0.0 {
                return Err(format!("`{spec}`: the direction must not be zero"));
            }
            let e = match rest.first() {
                Some(e) => parse_power(e, "irradiance")?,
                None => Vec3::splat(3.0),
            };
            let deg = match rest.get(1) {
                Some(a) => match a.trim().parse::<f32>() {
                    Ok(a) if (0.0..=45.0).contains(&a) => a,
                    _ => {
                        return Err(format!(
                            "`{spec}`: angular radius `{a}` must be 0..45 degrees"
                        ))
                    }
                },
                None => 0.0,
            };
            Light::Directional {
                dir: d.normalize(),
                irradiance: e,
                cos_max: if deg == 0.0 { 1.0 } else { cos_of_degrees(deg) },
            }
        }
        ["point", p, i] => Light::Point {
            position: v3(p)?,
            intensity: parse_power(i, "intensity")?,
        },
        ["sphere", c, r, l] => Light::Sphere {
            center: v3(c)?,
            radius: parse_positive(r).map_err(|e| format!("`{spec}`: radius {e}"))?,
            radiance: parse_power(l, "radiance")?,
        },
        ["sky", "uniform"] => Light::Sky(Sky::Uniform(Vec3::ONE)),
        ["sky", "uniform", l] | ["ambient", l] => {
            Light::Sky(Sky::Uniform(parse_power(l, "radiance")?))
        }
        ["sky", "gradient"] => return Ok(LightArg::GradientSky(1.0)),
        ["sky", "gradient", k] => {
            return parse_non_negative(k)
                .map(LightArg::GradientSky)
                .map_err(|e| format!("`{spec}`: {e}"))
        }
        _ => {
            return Err(format!(
                "`{spec}` is not a light: expected dir:X,Y,Z[:E[:DEG]], point:X,Y,Z:I, \
                 sphere:X,Y,Z:RADIUS:L, sky:uniform[:L], sky:gradient[:SCALE] or ambient:L"
            ))
        }
    };
    Ok(LightArg::Light(light))
}

/// Checked here, not only where --opacity-by uses it: a bad --opacity-tf without --opacity-by
/// (or a typo beside one that fails for another reason) must not pass silently.
fn parse_opacity_tf(s: &str) -> Result<String, String> {
    gtubes_style::TransferFunction::parse(s)
        .map(|_| s.to_string())
        .map_err(|e| e.to_string().replacen("--opacity-tf: ", "", 1))
}

fn parse_range(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected MIN,MAX, got `{s}`"))?;
    let p = |v: &str| match v.trim().parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("`{v}` is not a finite number in `{s}`")),
    };
    let (a, b) = (p(a)?, p(b)?);
    if a >= b {
        return Err(format!("`{s}`: MIN must be below MAX"));
    }
    Ok([a, b])
}

fn parse_unit_rgb(s: &str) -> Result<[f32; 3], String> {
    let v = parse_vec3(s)?;
    if v.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(format!("`{s}`: colour components must lie in [0, 1]"));
    }
    Ok(v.map(|c| c as f32))
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<&str> = s.split(',').collect();
    if v.len() != 3 {
        return Err(format!("expected X,Y,Z, got `{s}`"));
    }
    let mut out = [0.0; 3];
    for (o, t) in out.iter_mut().zip(&v) {
        *o = t
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("`{t}` is not a number in `{s}`"))?;
        if !o.is_finite() {
            return Err(format!("`{t}` is not finite in `{s}`"));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_vectors() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert!(parse_size("640").is_err());
        assert!(parse_size("0x10").is_err());
        assert_eq!(parse_vec3("1,-2,3.5"), Ok([1.0, -2.0, 3.5]));
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,nan,2").is_err());
        assert_eq!(parse_range("0.1,2"), Ok([0.1, 2.0]));
        assert!(parse_range("2,1").is_err());
        assert!(parse_positive("0").is_err() && parse_positive("-1").is_err());
        assert!(parse_unit_rgb("1,0.5,2").is_err());
    }

    #[test]
    fn lights() {
        use gtubes_render::{Light, Sky};
        let LightArg::Light(Light::Directional {
            dir,
            irradiance,
            cos_max,
        }) = parse_light("dir:0,-2,0:2:1").unwrap()
        else {
            panic!()
        };
        assert_eq!((dir.y, irradiance.x), (-1.0, 2.0));
        assert!(cos_max < 1.0);
        assert!(matches!(
            parse_light("point:1,2,3:0.5,1,1"),
            Ok(LightArg::Light(Light::Point { .. }))
        ));
        assert!(matches!(
            parse_light("sphere:0,0,0:2:5"),
            Ok(LightArg::Light(Light::Sphere { .. }))
        ));
        assert_eq!(
            parse_light("ambient:0.3"),
            Ok(LightArg::Light(Light::Sky(Sky::Uniform(
                gtubes_math::Vec3::splat(0.3)
            ))))
        );
        assert_eq!(
            parse_light("sky:gradient:2"),
            Ok(LightArg::GradientSky(2.0))
        );
        for bad in [
            "dir:0,0,0",
            "dir:1,0",
            "point:1,2,3",
            "sphere:0,0,0:-1:2",
            "sky:cloudy",
            "dir:0,1,0:-1",
            "dir:0,1,0:1:90",
            "spot:1",
        ] {
            assert!(parse_light(bad).is_err(), "{bad}");
        }
    }
}
