//! Flag groups that several commands flatten.

use clap::{Args, ValueEnum};

use gtubes_request::value::{
    parse_finite_f64, parse_light, parse_non_negative, parse_opacity_tf, parse_pixel_width,
    parse_positive, parse_positive_f64, parse_range, parse_size, parse_unit, parse_unit_rgb,
    parse_vec3, parse_view, LightSpec, ViewDir,
};

use super::values::{CameraPreset, MaterialArg, Renderer, TransparencyArg};

/// How the image is shaded: renderer, samples, lights, material. Shared by `render` and `bench`.
#[derive(Args, Debug, Clone)]
pub struct ShadingArgs {
    /// Renderer (default: raycast; `render demo` uses scivis with ambient occlusion and a key
    /// light, so the first image shows what gtubes is for).
    #[arg(long, value_enum)]
    pub renderer: Option<Renderer>,
    /// Samples per pixel: one-sample frames accumulated progressively, sample 0 through the
    /// pixel centre, the others jittered (anti-aliasing). Default: 4 for the ray caster, 16 for
    /// scivis, 64 for the path tracer. --depth is the centre ray's; colour, --normal and
    /// --albedo are means over the samples.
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
    pub light: Vec<LightSpec>,
    /// Ambient-occlusion rays per pixel sample (scivis only; refused with another renderer); 0
    /// leaves ambient light unoccluded.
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
    /// Camera up vector X,Y,Z (default: the named --view's, else 0,1,0).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub camera_up: Option<[f64; 3]>,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 40.0)]
    pub fovy: f64,
    /// Direction from the scene centre to the eye for the fitted view: X,Y,Z (default 0,0,1),
    /// or a named view of tractography's RAS+ frame with its up vector: axial (= superior,
    /// anterior up), inferior, sagittal (= left, superior up), right, coronal (= posterior,
    /// superior up), anterior. Axial and coronal are neurological (the subject's right on the
    /// image's right); inferior and anterior are their radiological opposites.
    #[arg(long, value_parser = parse_view, allow_hyphen_values = true, value_name = "X,Y,Z|NAME")]
    pub view: Option<ViewDir>,
    /// View preset without --camera-pos: `far` (the bounds fill the frame with a 5% margin; the
    /// default of render and view), `peers` (the bounding sphere fills the vertical field of
    /// view: the peer programs' camera and bench's default) or `near` (close to the centroid of
    /// the points, the densest part).
    #[arg(long, value_enum)]
    pub camera_preset: Option<CameraPreset>,
    /// Grow radii so that no tube projects narrower than W pixels (a visual aid for thin
    /// structures such as long axons, which otherwise alias into dots; it changes the geometry,
    /// as Embree's min-width curves do). Off (0) by default.
    #[arg(long, value_name = "W", value_parser = parse_pixel_width)]
    pub min_pixel_width: Option<f32>,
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
    /// Sample a volume (NIfTI .nii/.nii.gz, MRtrix .mif/.mih, VTK STRUCTURED_POINTS) at every
    /// point, trilinearly, and add it as the per-point attribute NAME (default: the file's
    /// name) for --color-by, --radius-by, --opacity-by; INDEX picks a volume of a 4-D file.
    /// Repeatable. Points and volume must share a frame (RAS+ mm, as .trk/.tck/TRX are read).
    #[arg(long, value_name = "FILE[:INDEX][:NAME]", value_parser = gtubes_request::sample::SampleSpec::parse)]
    pub sample: Vec<gtubes_request::sample::SampleSpec>,
    /// What points outside a sampled volume's box get: nan, nearest (the value at the nearest
    /// point of the box) or a number.
    #[arg(long, value_name = "nan|nearest|VALUE", default_value = "nan", allow_hyphen_values = true, value_parser = gtubes_request::sample::Outside::parse)]
    pub sample_outside: gtubes_request::sample::Outside,
}

/// Context beside the tubes: meshes and clips (`gtubes_request::context` has the syntax).
#[derive(Args, Debug, Clone, Default)]
pub struct ContextArgs {
    /// A triangle mesh beside the tubes (.obj, .ply, .stl, .gii, .vtk), in the same units;
    /// repeatable. FILE[:color=#RRGGBB,opacity=A,material=KIND]. The camera fit includes it.
    #[arg(long = "mesh", value_name = "FILE[:OPTS]", value_parser = gtubes_request::context::parse_mesh_spec)]
    pub meshes: Vec<gtubes_request::context::MeshSpec>,
    /// Cut the tubes, meshes and volume; repeatable. plane:X,Y,Z:NX,NY,NZ (removes the side the
    /// normal points to), box:X0,Y0,Z0:X1,Y1,Z1 or sphere:X,Y,Z:R (remove the inside), then
    /// options :cap (close the cut with the tubes' exact cross-section), :invert (remove the
    /// outside), :on=tubes|meshes|volume|all|meshK[+meshJ] (what it cuts; default all: tubes,
    /// meshes, the volume and its slices).
    #[arg(long = "clip", value_name = "SHAPE", value_parser = gtubes_request::context::parse_clip_spec)]
    pub clips: Vec<gtubes_world::Clip>,
    /// What shadow, AO and bounce rays see: the clipped scene, or the whole one (the removed
    /// part still shadows the cut).
    #[arg(long, value_name = "clipped|whole", value_parser = gtubes_request::context::parse_secondary)]
    pub clip_shadows: Option<gtubes_world::SecondaryRays>,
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

/// The volume beside the tubes and its slices (`render`, `bench`; see
/// `crates/request/src/volume.rs` and the README's "Volumes and slices").
#[derive(Args, Debug, Clone, Default)]
pub struct VolumeArgs {
    /// Volume file (.nii, .nii.gz, .mif, .mih, VTK STRUCTURED_POINTS .vtk), FILE:INDEX for one
    /// volume of a 4-D file; drawn as an emission-absorption medium between the tubes, in the
    /// tractograms' world frame (RAS+ mm).
    #[arg(long, value_name = "FILE[:INDEX]")]
    pub volume: Option<String>,
    /// Opacity transfer function of the volume, X:A,... as --opacity-tf: X is the value scaled
    /// from --volume-range to [0, 1], A the opacity of a slab --volume-unit thick (so the image
    /// does not change with the step or the voxel size); `off`: no volume, slices only.
    /// [default: 0:0,0.3:0,1:0.05]
    #[arg(long, value_name = "X:A,...|off", value_parser = parse_volume_tf_arg)]
    pub volume_tf: Option<String>,
    /// Volume values at 0 and 1 of the transfer function and the slices' grey ramp, MIN,MAX
    /// (default: the 2nd and 98th percentile).
    #[arg(long, value_name = "MIN,MAX", value_parser = gtubes_request::volume::parse_volume_range)]
    pub volume_range: Option<[f64; 2]>,
    /// Colour map of the volume (the tubes' maps; NAME_r reverses). [default: greys_r]
    #[arg(long, value_name = "NAME")]
    pub volume_colormap: Option<String>,
    /// Thickness (world units, mm) whose opacity --volume-tf gives. [default: 1]
    #[arg(long, value_name = "LENGTH", value_parser = parse_positive_f64)]
    pub volume_unit: Option<f64>,
    /// March step as a fraction of the smallest voxel size (each pixel sample jitters the
    /// positions, progressive frames average them). [default: 1]
    #[arg(long, value_name = "FRACTION", value_parser = parse_positive)]
    pub volume_step: Option<f32>,
    /// Sample the volume at the nearest voxel instead of trilinearly.
    #[arg(long)]
    pub volume_nearest: bool,
    /// Gradient shading of the volume (brightness 0.2 + 0.8 |n . d| from the field's gradient).
    #[arg(long)]
    pub volume_shading: bool,
    /// A slice through the volume (repeatable): i=INDEX, j=0.5 (a fraction: with a point),
    /// z=12.5mm (world), or plane:X,Y,Z:NX,NY,NZ; then :opacity=A|tf (default 1: hides what is
    /// behind it) and :color=gray|tf.
    #[arg(long = "slice", value_name = "SPEC", value_parser = gtubes_request::volume::parse_slice)]
    pub slice: Vec<gtubes_request::volume::SliceSpec>,
}

/// `--volume-tf`: checked here, kept as typed (`off` included).
fn parse_volume_tf_arg(s: &str) -> Result<String, String> {
    gtubes_request::volume::parse_volume_tf(s).map(|_| s.to_string())
}

impl VolumeArgs {
    /// The typed values as the request's overrides.
    pub fn overrides(&self) -> gtubes_request::volume::VolumeOverrides {
        use gtubes_request::volume::{parse_volume_tf, VolumeOverrides};
        VolumeOverrides {
            file: self.volume.as_deref().map(|v| {
                let (f, i) = gtubes_formats::split_volume_spec(v);
                (f.to_string(), i)
            }),
            tf: self
                .volume_tf
                .as_deref()
                .map(|t| parse_volume_tf(t).expect("checked by the flag parser")),
            range: self.volume_range,
            colormap: self.volume_colormap.clone(),
            unit: self.volume_unit,
            step: self.volume_step,
            nearest: self.volume_nearest.then_some(true),
            shading: self.volume_shading.then_some(true),
            slices: (!self.slice.is_empty()).then(|| self.slice.clone()),
        }
    }
}
