//! The four implementations of the paper's Table 1 (Han, Wald, Usher et al., EuroVis 2019),
//! selectable at run time so they can be measured against each other on the same scenes:
//!
//! | variant | BVH primitives | cone data | module |
//! |---|---|---|---|
//! | `combined-onthefly` | one per point: sphere + stump to parent | from the two spheres per test | the shipped `gtubes-scene` (4-lane SIMD) |
//! | `combined-onthefly-scalar` | same | same | `combined.rs`, scalar kernel |
//! | `combined-precomputed` | same | 44-byte record per point | `combined.rs` |
//! | `separate-onthefly` | every sphere, every stump | from the two spheres per test | `separate.rs` |
//! | `separate-precomputed` | same | 40-byte record per stump | `separate.rs` |
//!
//! The shipped hot path stays in `gtubes-scene`; this crate only adds the alternatives, each with
//! its own primitive arrays in BVH leaf order and its own `gtubes-bvh` tree, and answers
//! closest-hit queries exactly (no approximation in any variant: all render the same surface).
//! Each implements `gtubes-scene`'s `Traceable` (`trace.rs`), so [`VariantScene::render_into`]
//! times them all through the shipped renderers' one frame loop, with any renderer.
//!
//! ```
//! use gtubes_math::{Ray, Vec3};
//! use gtubes_variants::{Variant, VariantScene};
//! let set = gtubes_gen::y_branch();
//! let ray = Ray::new(Vec3::new(0.0, 2.0, 10.0), -Vec3::Z);
//! let want = gtubes_scene::Scene::build(&set).closest(&ray, 0.0, f32::INFINITY).unwrap().t;
//! for v in Variant::ALL {
//!     let scene = VariantScene::build(&set, v).unwrap();
//!     let t = scene.closest(&ray, 0.0, f32::INFINITY).unwrap().t;
//!     assert!((t - want).abs() <= 1e-5 * want, "{v}: {t} vs {want}");
//! }
//! ```
#![deny(missing_docs)]
// `!(g > 0.0)` rejects NaN along with non-positive values, on purpose (as in `gtubes-geom`).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod combined;
mod kinds;
mod precomputed;
mod separate;
mod trace;

pub use combined::{CombinedOnTheFly, CombinedPrecomputed, LinkRecord};
/// The separate primitives' boxes live beside the combined link's in `gtubes-geom`.
pub use gtubes_geom::{sphere_bounds, stump_bounds};
pub use precomputed::ConeData;
pub use separate::{Separate, SeparateOnTheFly, SeparatePrecomputed};
pub use trace::COLOR;

use gtubes_bvh::BuildOptions;
use gtubes_math::{Aabb, Ray, Vec3};
use gtubes_render::{Buffers, Camera, Frame, RenderSettings, SetupError};
use gtubes_scene::Scene;
use gtubes_tubes::TubeSet;

/// One of the implementations (crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Variant {
    /// The shipped scene: combined links, cone data on the fly, 4-lane SIMD link kernel.
    #[default]
    CombinedOnTheFly,
    /// The shipped layout with the scalar link kernel.
    CombinedOnTheFlyScalar,
    /// Combined links with precomputed cone records.
    CombinedPrecomputed,
    /// Separate sphere and stump primitives, cone data on the fly.
    SeparateOnTheFly,
    /// Separate sphere and stump primitives, precomputed cone records.
    SeparatePrecomputed,
}

impl Variant {
    /// Every variant, the shipped one first.
    pub const ALL: [Variant; 5] = [
        Variant::CombinedOnTheFly,
        Variant::CombinedOnTheFlyScalar,
        Variant::CombinedPrecomputed,
        Variant::SeparateOnTheFly,
        Variant::SeparatePrecomputed,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Variant::CombinedOnTheFly => "combined-onthefly",
            Variant::CombinedOnTheFlyScalar => "combined-onthefly-scalar",
            Variant::CombinedPrecomputed => "combined-precomputed",
            Variant::SeparateOnTheFly => "separate-onthefly",
            Variant::SeparatePrecomputed => "separate-precomputed",
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Variant {
    type Err = VariantError;
    fn from_str(s: &str) -> Result<Variant, VariantError> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| VariantError::Unknown(s.to_string()))
    }
}

/// Why a variant could not be chosen or built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VariantError {
    /// A name that is none of [`Variant::ALL`].
    #[error("unknown variant `{0}` (expected one of: combined-onthefly, combined-onthefly-scalar, combined-precomputed, separate-onthefly, separate-precomputed)")]
    Unknown(String),
    /// More primitives than the BVH can index.
    #[error("scene too large for this variant: {0}")]
    TooLarge(String),
}

/// A closest hit: what the renderers need of a variant's hit.
#[derive(Clone, Copy, Debug)]
pub struct TraceHit {
    /// Distance along the unit ray.
    pub t: f32,
    /// Unit outward normal.
    pub normal: Vec3,
    /// Index of the hit primitive in its array (with `surface`, names the convex piece hit, so
    /// secondary rays can recognise self hits).
    pub slot: u32,
    /// Which piece: a sphere or a stump's lateral surface.
    pub surface: gtubes_geom::Surface,
}

/// Bytes a variant holds, counted from the arrays it allocated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Memory {
    /// Primitive records and everything the ray test reads besides the BVH.
    pub geometry: usize,
    /// BVH nodes.
    pub bvh: usize,
    /// Links in the tube set, the denominator of bytes per link.
    pub links: usize,
    /// BVH primitives (points for combined links; points plus visible stumps for separate).
    pub primitives: usize,
}

impl Memory {
    /// (geometry + BVH) / links, as `gtubes info` reports it for the shipped scene.
    pub fn bytes_per_link(&self) -> f64 {
        if self.links == 0 {
            return 0.0;
        }
        (self.geometry + self.bvh) as f64 / self.links as f64
    }
}

/// A closest-hit scene: what each variant implements; `trace.rs` turns it into `Traceable`.
pub trait Tracer: Sync {
    /// Nearest surface hit with `t_min < t < t_max`; `ray.dir` unit length.
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit>;
    /// Bytes held.
    fn memory(&self) -> Memory;
    /// Box of all primitives.
    fn bounds(&self) -> Aabb;
}

impl Tracer for Scene {
    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit> {
        Scene::closest(self, ray, t_min, t_max).map(|h| TraceHit {
            t: h.t,
            normal: h.normal,
            slot: h.slot,
            surface: h.surface,
        })
    }

    fn memory(&self) -> Memory {
        let m = Scene::memory(self);
        Memory {
            geometry: m.geometry,
            bvh: m.bvh,
            links: m.links,
            primitives: self.points(),
        }
    }

    fn bounds(&self) -> Aabb {
        Scene::bounds(self)
    }
}

/// Any variant, built. Matched once per frame ([`VariantScene::render_into`]); per-ray calls
/// through [`VariantScene::closest`] are for tests and tools.
pub enum VariantScene {
    /// [`Variant::CombinedOnTheFly`].
    Shipped(Scene),
    /// [`Variant::CombinedOnTheFlyScalar`].
    CombinedScalar(CombinedOnTheFly),
    /// [`Variant::CombinedPrecomputed`].
    CombinedPrecomputed(CombinedPrecomputed),
    /// [`Variant::SeparateOnTheFly`].
    SeparateOnTheFly(SeparateOnTheFly),
    /// [`Variant::SeparatePrecomputed`].
    SeparatePrecomputed(SeparatePrecomputed),
}

/// Calls `$body` with `$t` bound to the concrete tracer.
macro_rules! each {
    ($s:expr, $t:ident => $body:expr) => {
        match $s {
            VariantScene::Shipped($t) => $body,
            VariantScene::CombinedScalar($t) => $body,
            VariantScene::CombinedPrecomputed($t) => $body,
            VariantScene::SeparateOnTheFly($t) => $body,
            VariantScene::SeparatePrecomputed($t) => $body,
        }
    };
}

impl VariantScene {
    /// Builds `variant` with the shipped BVH options.
    pub fn build(set: &TubeSet, variant: Variant) -> Result<VariantScene, VariantError> {
        Self::build_with(set, variant, &BuildOptions::default())
    }

    /// Builds `variant` with the given BVH options (all variants use the same ones).
    pub fn build_with(
        set: &TubeSet,
        variant: Variant,
        opts: &BuildOptions,
    ) -> Result<VariantScene, VariantError> {
        Ok(match variant {
            Variant::CombinedOnTheFly => {
                if set.len() > gtubes_bvh::MAX_PRIMITIVES {
                    return Err(VariantError::TooLarge(format!(
                        "{} points exceed the limit of {}",
                        set.len(),
                        gtubes_bvh::MAX_PRIMITIVES
                    )));
                }
                let o = gtubes_scene::SceneOptions {
                    bvh: opts.clone(),
                    ..Default::default()
                };
                VariantScene::Shipped(Scene::build_with(set, &o))
            }
            Variant::CombinedOnTheFlyScalar => {
                VariantScene::CombinedScalar(CombinedOnTheFly::build(set, opts)?)
            }
            Variant::CombinedPrecomputed => {
                VariantScene::CombinedPrecomputed(CombinedPrecomputed::build(set, opts)?)
            }
            Variant::SeparateOnTheFly => {
                VariantScene::SeparateOnTheFly(SeparateOnTheFly::build(set, opts)?)
            }
            Variant::SeparatePrecomputed => {
                VariantScene::SeparatePrecomputed(SeparatePrecomputed::build(set, opts)?)
            }
        })
    }

    /// Which variant this is.
    pub fn variant(&self) -> Variant {
        match self {
            VariantScene::Shipped(_) => Variant::CombinedOnTheFly,
            VariantScene::CombinedScalar(_) => Variant::CombinedOnTheFlyScalar,
            VariantScene::CombinedPrecomputed(_) => Variant::CombinedPrecomputed,
            VariantScene::SeparateOnTheFly(_) => Variant::SeparateOnTheFly,
            VariantScene::SeparatePrecomputed(_) => Variant::SeparatePrecomputed,
        }
    }

    /// Nearest hit (dispatches per call: use [`VariantScene::render_into`] for frames).
    pub fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit> {
        each!(self, t => Tracer::closest(t, ray, t_min, t_max))
    }

    /// Bytes held.
    pub fn memory(&self) -> Memory {
        each!(self, t => Tracer::memory(t))
    }

    /// Box of all primitives.
    pub fn bounds(&self) -> Aabb {
        each!(self, t => Tracer::bounds(t))
    }

    /// [`RenderSettings::check`] for this variant (refuses transparency: `trace.rs`).
    pub fn check(&self, settings: &RenderSettings) -> Result<(), SetupError> {
        each!(self, t => settings.check(t))
    }

    /// One frame (or `settings.spp` accumulated ones) of any renderer into reused buffers
    /// (`gtubes_render::render_into`), monomorphised for the variant.
    pub fn render_into<'b>(
        &self,
        cam: &Camera,
        settings: &RenderSettings,
        buffers: &'b mut Buffers,
    ) -> &'b Frame {
        each!(self, t => gtubes_render::render_into(t, cam, settings, buffers, |_, _| {}))
    }

    /// [`VariantScene::render_into`] into fresh buffers.
    pub fn render(&self, cam: &Camera, settings: &RenderSettings) -> Frame {
        each!(self, t => gtubes_render::render(t, cam, settings))
    }
}

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
