//! Renderers for gtubes. They see only the scene query API, the [`Traceable`] trait of
//! `gtubes-scene` (closest hit, occlusion, surfaces along a ray, bounds), never the BVH: a
//! renderer can be changed without reading traversal code, and every renderer draws every scene
//! that implements the trait (the tube scene, the triangle mesh of `gtubes-mesh`, the Table 1
//! variants), monomorphised, with no `dyn` per ray.
//!
//! ```
//! use gtubes_render::{render, Camera, RenderSettings};
//! let scene = gtubes_scene::Scene::build(&gtubes_gen::y_branch());
//! let cam = Camera::fit(scene.bounds(), 64, 48, 40.0);
//! let frame = render(&scene, &cam, &RenderSettings::default());
//! assert_eq!(frame.depth.len(), 64 * 48);
//! assert!(frame.depth.iter().any(|d| d.is_finite()));
//! ```
#![deny(missing_docs)]

mod camera;
pub mod colormap;
mod film;
pub mod light;
pub mod material;
pub mod renderer;
pub mod sampling;

pub use camera::{usable_up, Camera, CameraError, Fit, Pose, OUTLINE_SPHERES};
pub use colormap::{Colormap, COLORMAPS};
pub use film::{Frame, Tonemap};
pub use gtubes_scene::{SurfaceMode, Traceable};
pub use light::{Light, Sky};
pub use material::Material;
pub use renderer::{
    default_lights, render, render_bands, render_cancellable, render_into, render_progressive,
    surface_counts, Aovs, Buffers, MaterialError, RenderSettings, RendererKind, SetupError,
    Transparency,
};

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
