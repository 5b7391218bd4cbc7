//! Low-level arguments: what the user typed, parsed by clap and not yet checked against data.

use clap::{Args, Parser, Subcommand, ValueEnum};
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
    /// Print counts, bounds and memory of INPUT.
    Info(InfoArgs),
    /// Measure load, BVH build and frame times of INPUT.
    Bench(BenchArgs),
    /// Convert INPUT to OUTPUT (.gtubes, .swc, .vtk or .tubes, by extension), applying the
    /// style flags (radius rules, type selection) on the way.
    Convert(ConvertArgs),
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Renderer {
    /// Primary rays, eye-light shading.
    Raycast,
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
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX")]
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
    #[arg(long, value_parser = parse_range, value_name = "MIN,MAX")]
    pub color_range: Option<[f32; 2]>,
    /// One colour for everything, R,G,B in [0, 1] (linear).
    #[arg(long, value_parser = parse_unit_rgb)]
    pub color: Option<[f32; 3]>,
    /// Keep only these SWC types: soma, axon, basal, apical, dendrite (basal + apical),
    /// undefined, or numbers, comma-separated.
    #[arg(long, value_name = "LIST")]
    pub types: Option<String>,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Input file (.swc, .trk, .tck, .trx, .vtk, .gtubes, .tubes, .txt) or `demo`.
    pub input: String,
    /// Output image (.png).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Renderer.
    #[arg(long, value_enum, default_value_t = Renderer::Raycast)]
    pub renderer: Renderer,
    /// Also write the depth AOV: float32 .npy of shape (H, W), +inf where the ray misses.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Background colour R,G,B in [0, 1] (linear).
    #[arg(long, value_parser = parse_vec3, default_value = "0,0,0")]
    pub background: [f64; 3],
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Input file or `demo`.
    pub input: String,
    /// Output file: .gtubes (native, memory-mappable), .swc, .vtk (legacy, for ParaView and
    /// vtkTubeFilter) or .tubes (the peer benchmarks' format).
    pub output: PathBuf,
    #[command(flatten)]
    pub style: StyleArgs,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Input file or `demo`.
    pub input: String,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Worker threads for the BVH build (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Input file or `demo`.
    pub input: String,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub style: StyleArgs,
    /// Frames to time (after one warm-up frame).
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Renderer.
    #[arg(long, value_enum, default_value_t = Renderer::Raycast)]
    pub renderer: Renderer,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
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
}
