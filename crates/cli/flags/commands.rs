//! One argument struct per command.

use clap::Args;
use std::path::PathBuf;

use super::groups::{CameraArgs, ContextArgs, MeshQualityArgs, ShadingArgs, StyleArgs, VolumeArgs};
use super::values::{Explicit, MpiCompositeArg, MpiModeArg, Renderer, TonemapArg, TransparencyArg};
use gtubes_request::value::{parse_finite, parse_unit, parse_vec3};

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// Input file (.swc, .trk, .tck, .trx, .vtk, .gtubes, .tubes, .txt), a scene file (.toml,
    /// see docs/scene-files.md; flags override it) or `demo`.
    pub input: String,
    /// Output image, by extension: .png (sRGB after --exposure and --tonemap), .exr (linear
    /// HDR, 32-bit float RGB) or .npy (linear float32, H x W x 3). Every output is checked
    /// before the render and written under a temporary name: a failed run leaves none.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    #[command(flatten)]
    pub shading: ShadingArgs,
    #[command(flatten)]
    pub context: ContextArgs,
    #[command(flatten)]
    pub volume: VolumeArgs,
    /// Exposure in stops (the PNG shows radiance x 2^EXPOSURE; .exr, .npy and --hdr stay
    /// linear).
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
    /// Background colour R,G,B in [0, 1] (linear) of rays that miss. Where a sky light
    /// (`--light sky:...`, the path tracer's default gradient sky) is seen instead, the sky shows
    /// and the background does not.
    #[arg(long, value_parser = parse_vec3, default_value = "0,0,0")]
    pub background: [f64; 3],
    /// Under MPI (a gtubes built with the feature `mpi`, started by `mpirun` or `srun`): how the
    /// ranks share the frame. image (the default): each rank loads the scene and renders a
    /// share of the bands, any renderer; data: each rank keeps the links of its brick of space
    /// and renders them, the fragments composited in depth order (the ray caster and scivis,
    /// opaque or transparent; --spp 1). Rank 0 writes every output.
    #[arg(long, value_enum)]
    pub mpi_mode: Option<MpiModeArg>,
    /// With --mpi-mode data: how the fragments are composited. direct (the default): each
    /// band of pixels is blended by its owner rank, then sent to rank 0; gather: rank 0 gets
    /// every fragment and blends the whole image.
    #[arg(long, value_enum, default_value = "direct")]
    pub mpi_composite: MpiCompositeArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Memory layout of the tube scene: f32 (the exact input, ~34 B per link), compact (~14 B
    /// per link, points snapped to a power-of-two grid; the step is reported) or auto (compact
    /// when f32 would exceed 70% of physical memory).
    #[arg(long, value_parser = parse_layout)]
    pub layout: Option<gtubes_request::layout::Layout>,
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
    #[command(flatten)]
    pub context: ContextArgs,
    #[command(flatten)]
    pub volume: VolumeArgs,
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
    /// Render at 1/N resolution while the camera moves (default: picked from the measured ray
    /// rate; 1: always full resolution).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub motion_factor: Option<u32>,
    /// Where P saves gtubes-view-NNN.png.
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub screenshot_dir: PathBuf,
    /// Save FILE (PNG) from the first full-resolution frame after --screenshot-after-frames
    /// frames (default 1).
    #[arg(long, value_name = "FILE")]
    pub screenshot: Option<PathBuf>,
    /// Frames to show before the scripted --screenshot.
    #[arg(long, value_name = "N", requires = "screenshot")]
    pub screenshot_after_frames: Option<u64>,
    /// Close the window after N frames (and after a due --screenshot).
    #[arg(long, value_name = "N")]
    pub exit_after_frames: Option<u64>,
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
    /// Build the BVH to report its size (a prebuilt .gtscene has it without a build).
    #[arg(long)]
    pub bvh: bool,
    /// For a .gtscene: check the checksum of every section too (reads the whole file).
    #[arg(long)]
    pub verify: bool,
    /// Worker threads for the BVH build (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Memory layout of the tube scene: f32 (the exact input, ~34 B per link), compact (~14 B
    /// per link, points snapped to a power-of-two grid; the step is reported) or auto (compact
    /// when f32 would exceed 70% of physical memory).
    #[arg(long, value_parser = parse_layout)]
    pub layout: Option<gtubes_request::layout::Layout>,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

#[derive(Args, Debug, Clone)]
pub struct BuildArgs {
    /// Input file, scene file (.toml) or `demo`.
    pub input: String,
    /// The prebuilt scene to write (.gtscene).
    #[arg(short, long)]
    pub output: std::path::PathBuf,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Worker threads for the BVH build (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Build in buckets of at most N links, one at a time, writing each into the file
    /// (bounded memory: 4 B per point and one bucket's build; a .gtubes input is mapped in
    /// place, any other (.tubes, .tck, .trk, .trx, .vtk, .swc, .txt) converted in pieces to a
    /// temporary .gtubes beside the output first). Default: buckets of 4M links for inputs above 8M
    /// links, the in-memory build below.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "in_memory")]
    pub bucket_links: Option<u64>,
    /// Build in memory whatever the size (~90 B per link at the peak).
    #[arg(long)]
    pub in_memory: bool,
    /// Memory layout of the scene written: f32 (the exact input, ~34 B per link) or compact
    /// (~15 B per link, points snapped to a power-of-two grid; the step is reported). auto
    /// picks compact when f32 would exceed 70% of physical memory.
    #[arg(long, value_parser = parse_layout)]
    pub layout: Option<gtubes_request::layout::Layout>,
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
    #[command(flatten)]
    pub volume: VolumeArgs,
    /// Implementation variant of the paper's Table 1 (crates/variants): combined-onthefly
    /// (shipped), combined-onthefly-scalar, combined-precomputed, separate-onthefly or
    /// separate-precomputed. Times primary rays (depth + eye light) through the variants' ray
    /// caster; without it, the shipped scene through the shipped renderer.
    #[arg(long, value_parser = parse_variant)]
    pub variant: Option<gtubes_variants::Variant>,
    /// Under MPI (a gtubes built with the feature `mpi`, started by `mpirun` or `srun`): how the
    /// ranks share the frame. image (the default): each rank loads the scene and renders a
    /// share of the bands, any renderer; data: each rank keeps the links of its brick of space
    /// and renders them, the fragments composited in depth order (the ray caster and scivis,
    /// opaque or transparent; --spp 1). Rank 0 writes every output.
    #[arg(long, value_enum)]
    pub mpi_mode: Option<MpiModeArg>,
    /// With --mpi-mode data: how the fragments are composited. direct (the default): each
    /// band of pixels is blended by its owner rank, then sent to rank 0; gather: rank 0 gets
    /// every fragment and blends the whole image.
    #[arg(long, value_enum, default_value = "direct")]
    pub mpi_composite: MpiCompositeArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Memory layout of the tube scene: f32 (the exact input, ~34 B per link), compact (~14 B
    /// per link, points snapped to a power-of-two grid; the step is reported) or auto (compact
    /// when f32 would exceed 70% of physical memory).
    #[arg(long, value_parser = parse_layout)]
    pub layout: Option<gtubes_request::layout::Layout>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Bench the tessellated scene instead (triangles in the same BVH and ray caster, the same
    /// camera): the paper's Table 3 baseline. Takes --quality, --sides, --sphere-stacks, --caps.
    #[arg(long)]
    pub tessellate: bool,
    #[command(flatten)]
    pub mesh_quality: MeshQualityArgs,
    #[command(flatten)]
    pub context: ContextArgs,
    /// Flags typed on the command line (filled in by `main`).
    #[arg(skip)]
    pub explicit: Explicit,
}

fn parse_variant(s: &str) -> Result<gtubes_variants::Variant, String> {
    s.parse()
        .map_err(|e: gtubes_variants::VariantError| e.to_string())
}

#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// What to generate: tornado (Crawfis), abc (Arnold–Beltrami–Childress), double-gyre
    /// (Shadden et al.), or bundle (a dense DTI-like fibre bundle).
    pub kind: String,
    /// Number of lines (seeds).
    #[arg(long)]
    pub lines: Option<usize>,
    /// RK4 steps per line (flows) or points per fibre (bundle).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Aim for about this many links instead of --lines (flows: lines = links / steps).
    #[arg(long)]
    pub links: Option<usize>,
    /// RK4 step size (default: per field).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Pathlines (time-dependent) instead of streamlines.
    #[arg(long)]
    pub pathlines: bool,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Constant radius.
    #[arg(long)]
    pub radius: Option<f32>,
    /// `speed`: radius encodes the flow speed, as in the paper's tornado.
    #[arg(long, value_name = "speed")]
    pub radius_by: Option<String>,
    /// Radii of the slowest and fastest points for --radius-by speed, MIN,MAX.
    #[arg(long, value_name = "MIN,MAX")]
    pub radius_range: Option<String>,
    /// Output file (.gtubes, .swc, .vtk, .tubes).
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct AssembleArgs {
    /// Base neurons (SWC or any input format), chosen at random for each copy.
    #[arg(required = true)]
    pub bases: Vec<String>,
    /// Number of neurons to place.
    #[arg(long)]
    pub count: usize,
    /// Side of the cube the somata are placed in (default: grows with cbrt(count) so the density
    /// stays constant).
    #[arg(long = "box")]
    pub box_size: Option<f32>,
    /// Density factor for the default box (1 = bases about one diameter apart).
    #[arg(long, default_value_t = 1.0)]
    pub density: f32,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output file (.gtubes, .swc, .vtk, .tubes).
    #[arg(short, long)]
    pub output: PathBuf,
}

fn parse_layout(s: &str) -> Result<gtubes_request::layout::Layout, String> {
    s.parse()
}
