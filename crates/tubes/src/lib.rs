//! The tube set: a list of control points, each a sphere with the index of its predecessor.
//!
//! Every point is a sphere; every point with a predecessor adds a *link*, the convex hull of its
//! sphere and its predecessor's (Han et al. 2019, §3). Several points may share a predecessor
//! (a bifurcation). A [`TubeSet`] is only ever built through [`TubeSet::new`], which validates, so
//! everything downstream (BVH, intersectors, renderers) may assume finite coordinates,
//! non-negative radii, in-range predecessors and no cycles.
//!
//! ```
//! use gtubes_math::{Sphere, Vec3};
//! use gtubes_tubes::TubeSet;
//! let pts = vec![Sphere::new(Vec3::ZERO, 1.0), Sphere::new(Vec3::X * 4.0, 0.5)];
//! let set = TubeSet::new(pts, &[-1, 0]).unwrap();
//! assert_eq!(set.stats().links, 1);
//! ```
#![deny(missing_docs)]

mod stats;
mod validate;

pub use stats::{LinkKind, TubeStats};
pub use validate::TubeError;

use gtubes_math::Sphere;

/// Marks a point that starts a line or a tree (the `-1` of the input formats).
pub const NO_PARENT: u32 = u32::MAX;

/// Validated control points. Structure of arrays: the intersector touches only `points` and
/// `parent`; colours are gathered once per hit.
#[derive(Clone, Debug, Default)]
pub struct TubeSet {
    /// Sphere of each control point.
    pub points: Vec<Sphere>,
    /// Predecessor of each point, or [`NO_PARENT`]. Always `< points.len()`, never forming a cycle.
    pub parent: Vec<u32>,
    /// Optional per-point colour (linear RGB in `[0, 1]`); empty means the default colour.
    pub colors: Vec<[f32; 3]>,
    /// Optional per-point opacity in `[0, 1]`, interpolated along links like the colour; empty
    /// means opaque (a renderer-wide opacity still applies).
    pub opacity: Vec<f32>,
    /// Optional per-point material id, an index into the renderer's material list (one entry
    /// per data file of a scene file); empty means every point uses material 0. Ids live here,
    /// not in the renderer, so merging files carries them with the points they belong to.
    pub material: Vec<u16>,
}

impl TubeSet {
    /// Validates and builds a tube set. `parent[i] < 0` starts a line.
    ///
    /// Errors name the first offending point: NaN or infinite values, a negative radius, a
    /// predecessor out of range, or a cycle in the predecessor graph (a point that is its own
    /// ancestor).
    pub fn new(points: Vec<Sphere>, parent: &[i64]) -> Result<TubeSet, TubeError> {
        let parent = validate::validate(&points, parent)?;
        Ok(TubeSet {
            points,
            parent,
            colors: Vec::new(),
            opacity: Vec::new(),
            material: Vec::new(),
        })
    }

    /// Attaches per-point colours; the length must equal the number of points.
    pub fn with_colors(mut self, colors: Vec<[f32; 3]>) -> Result<TubeSet, TubeError> {
        if colors.len() != self.points.len() {
            return Err(TubeError::ColorCount {
                colors: colors.len(),
                points: self.points.len(),
            });
        }
        if let Some(i) = colors.iter().position(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(TubeError::NonFinite {
                point: i,
                what: "colour",
            });
        }
        self.colors = colors;
        Ok(self)
    }

    /// Attaches per-point opacities; the length must equal the number of points and every
    /// value must lie in `[0, 1]`.
    pub fn with_opacity(mut self, opacity: Vec<f32>) -> Result<TubeSet, TubeError> {
        if opacity.len() != self.points.len() {
            return Err(TubeError::OpacityCount {
                values: opacity.len(),
                points: self.points.len(),
            });
        }
        if let Some(i) = opacity.iter().position(|a| !(0.0..=1.0).contains(a)) {
            return Err(TubeError::Opacity {
                point: i,
                value: opacity[i],
            });
        }
        self.opacity = opacity;
        Ok(self)
    }

    /// Attaches per-point material ids; the length must equal the number of points. Whether
    /// each id names a material is checked by the renderer, which owns the material list.
    pub fn with_materials(mut self, material: Vec<u16>) -> Result<TubeSet, TubeError> {
        if material.len() != self.points.len() {
            return Err(TubeError::MaterialCount {
                materials: material.len(),
                points: self.points.len(),
            });
        }
        self.material = material;
        Ok(self)
    }

    /// Number of control points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Counts and bounds for `gtubes info`.
    pub fn stats(&self) -> TubeStats {
        stats::compute(self)
    }

    /// Classifies the link from point `i` to its predecessor, `None` for a root.
    pub fn link_kind(&self, i: usize) -> Option<LinkKind> {
        let p = self.parent[i];
        (p != NO_PARENT).then(|| LinkKind::of(&self.points[i], &self.points[p as usize]))
    }
}

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
