//! The value enums of the flags (clap's mirrors of the library's, converted in
//! `crate::request`) and the record of which flags were typed.

use clap::ValueEnum;
use std::collections::HashSet;

/// How opacity is rendered.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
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

/// How an MPI job shares a frame (builds with the feature `mpi`, under `mpirun` or `srun`).
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MpiModeArg {
    /// Every rank loads the whole scene and renders a share of the bands; any renderer.
    Image,
    /// Every rank keeps the links of its brick of space (plus ghosts); the ray caster and
    /// scivis, opaque or transparent, composited sort-last.
    Data,
}

/// How a data-parallel MPI job composites the ranks' fragments.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MpiCompositeArg {
    /// Direct send: each rank sends the fragments of each band of pixels to the band's owner,
    /// the owners blend them and send the finished pixels to rank 0.
    Direct,
    /// Every rank sends all its fragments to rank 0, which blends the whole image.
    Gather,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Renderer {
    /// Primary rays, eye-light shading.
    Raycast,
    /// Lights with hard or soft shadows, ambient occlusion, Blinn-Phong (OSPRay's scivis).
    Scivis,
    /// Path tracer: next-event estimation, MIS, Russian roulette, materials.
    Pathtracer,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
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

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TonemapArg {
    /// ACES for the path tracer, clamp for the others.
    Auto,
    /// Clip at 1.
    Clamp,
    /// ACES filmic curve (soft highlights).
    Aces,
}

/// Camera presets of the paper's evaluation.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CameraPreset {
    /// The tight fit: the bounds fill the frame with a 5% margin.
    #[default]
    Far,
    /// The peer programs' fit: the bounding sphere just fills the vertical field of view.
    Peers,
    /// A close view into the densest part: looking at the centroid of the points from
    /// `NEAR_FRACTION` of the fitted distance.
    Near,
}

/// The argument ids (clap's, i.e. the field names) the user typed on the command line, so a
/// scene file's values apply only where no flag was given.
#[derive(Clone, Debug, Default)]
pub struct Explicit {
    typed: HashSet<String>,
    /// Every flag counts as given (a plain data file takes every value the flags have).
    all: bool,
}

impl Explicit {
    /// The ids of `m` whose values came from the command line (not defaults).
    pub fn from_matches(m: Option<&clap::ArgMatches>) -> Explicit {
        let Some(m) = m else {
            return Explicit::default();
        };
        Explicit {
            typed: m
                .ids()
                .filter(|id| {
                    m.value_source(id.as_str()) == Some(clap::parser::ValueSource::CommandLine)
                })
                .map(|id| id.as_str().to_string())
                .collect(),
            all: false,
        }
    }

    /// Every flag, typed or not.
    pub fn all() -> Explicit {
        Explicit {
            typed: HashSet::new(),
            all: true,
        }
    }

    /// Whether the flag with field name `id` was typed.
    pub fn has(&self, id: &str) -> bool {
        self.all || self.typed.contains(id)
    }
}
