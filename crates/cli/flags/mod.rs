//! Low-level arguments: what the user typed, parsed by clap and not yet checked against data
//! (ripgrep's `lowargs`). The value parsers are the library's (`gtubes_request::value`), shared
//! with the scene file; `crate::request` turns these structs into a `gtubes_request::Request`.
//!
//! - `values`: the value enums and which flags were typed (`Explicit`),
//! - `groups`: the flag groups several commands flatten (camera, shading, style, mesh quality),
//! - `commands`: one struct per command.

mod commands;
mod groups;
mod values;

use clap::{Parser, Subcommand};

pub use commands::*;
pub use groups::*;
pub use values::*;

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
    /// fly (WASD/QE), R renderer, +/- radius, V volume, N/[/]/H slices, G/,/./X clip plane, P
    /// screenshot, C print camera, Esc quit (the keys are listed after the options).
    #[command(after_help = gtubes_viewer::CONTROLS)]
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
    Generate(GenerateArgs),
    /// Place COUNT randomly chosen, randomly rotated copies of base neurons in a box (the
    /// paper's neuron assemblies).
    Assemble(AssembleArgs),
}
