//! The tube set: a list of control points, each a sphere with the index of its predecessor.
//!
//! Every point is a sphere; every point with a predecessor adds a *link*, the convex hull of its
//! sphere and its predecessor's (Han et al. 2019, §3). Several points may share a predecessor
//! (a bifurcation). A [`TubeSet`] is only ever built through [`TubeSet::new`] (or [`TubeSet::from_indices`]),
//! which validates, and changed only through checked methods, so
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
#[cfg(test)]
mod tests;
mod validate;

pub use stats::{LinkKind, TubeStats, STATS_RUN};
pub use validate::{
    check_acyclic, check_predecessors, check_spheres, predecessors_precede, TubeError,
};

use gtubes_math::Sphere;

/// Marks a point that starts a line or a tree (the `-1` of the input formats).
pub const NO_PARENT: u32 = u32::MAX;

/// The most control points a tube set may hold: indices are `u32` and [`NO_PARENT`] is
/// reserved, so the largest index is `u32::MAX - 1`.
pub const MAX_POINTS: u64 = NO_PARENT as u64 - 1;

/// Checks that `points` control points fit the `u32` indices. This is the one place the
/// limit is checked: readers and generators call it before they allocate, [`TubeSet::new`]
/// and [`TubeSet::merge`] call it before they build.
pub fn check_point_count(points: u64) -> Result<(), TubeError> {
    if points > MAX_POINTS {
        return Err(TubeError::TooMany { points });
    }
    Ok(())
}

/// Validated control points. Structure of arrays: the intersector touches only `points` and
/// `parent`; colours are gathered once per hit.
///
/// The fields are private so that the invariant cannot be broken after construction: every
/// change goes through a method that checks its input and leaves the set unchanged on error.
#[derive(Clone, Debug, Default)]
pub struct TubeSet {
    /// Sphere of each control point: finite centre, finite radius `>= 0`.
    points: Vec<Sphere>,
    /// Predecessor of each point, or [`NO_PARENT`]. Always `< points.len()`, never forming a cycle.
    parent: Vec<u32>,
    /// Empty, or one finite linear RGB colour per point.
    colors: Vec<[f32; 3]>,
    /// Empty, or one opacity in `[0, 1]` per point.
    opacity: Vec<f32>,
    /// Empty, or one material id per point.
    material: Vec<u16>,
}

impl TubeSet {
    /// Validates and builds a tube set. `parent[i] < 0` starts a line.
    ///
    /// Errors name the first offending point: NaN or infinite values, a negative radius, a
    /// predecessor out of range, or a cycle in the predecessor graph (a point that is its own
    /// ancestor).
    pub fn new(points: Vec<Sphere>, parent: &[i64]) -> Result<TubeSet, TubeError> {
        let parent = validate::validate(&points, parent)?;
        Ok(TubeSet::checked(points, parent))
    }

    /// As [`TubeSet::new`], with predecessors already as `u32` indices ([`NO_PARENT`] starts a
    /// line), as generators produce them. Validates the same way.
    pub fn from_indices(points: Vec<Sphere>, parent: Vec<u32>) -> Result<TubeSet, TubeError> {
        validate::validate_indices(&points, &parent)?;
        Ok(TubeSet::checked(points, parent))
    }

    /// Wraps fields that were validated.
    fn checked(points: Vec<Sphere>, parent: Vec<u32>) -> TubeSet {
        TubeSet {
            points,
            parent,
            colors: Vec::new(),
            opacity: Vec::new(),
            material: Vec::new(),
        }
    }

    /// Sphere of each control point (finite centre, finite radius `>= 0`).
    pub fn points(&self) -> &[Sphere] {
        &self.points
    }

    /// Predecessor of each point, or [`NO_PARENT`]: always `< len()`, never forming a cycle.
    pub fn parent(&self) -> &[u32] {
        &self.parent
    }

    /// Per-point colour (linear RGB, finite); empty means the renderer's default colour.
    pub fn colors(&self) -> &[[f32; 3]] {
        &self.colors
    }

    /// Per-point opacity in `[0, 1]`, interpolated along links like the colour; empty means
    /// opaque (a renderer-wide opacity still applies).
    pub fn opacity(&self) -> &[f32] {
        &self.opacity
    }

    /// Per-point material id, an index into the renderer's material list (one entry per data
    /// file of a scene file); empty means every point uses material 0. Ids live here, not in
    /// the renderer, so merging files carries them with the points they belong to.
    pub fn material(&self) -> &[u16] {
        &self.material
    }

    /// Attaches per-point colours; see [`TubeSet::set_colors`].
    pub fn with_colors(mut self, colors: Vec<[f32; 3]>) -> Result<TubeSet, TubeError> {
        self.set_colors(colors)?;
        Ok(self)
    }

    /// Replaces the per-point colours; the length must equal the number of points (or be 0,
    /// which drops them) and every component must be finite.
    pub fn set_colors(&mut self, colors: Vec<[f32; 3]>) -> Result<(), TubeError> {
        if !colors.is_empty() && colors.len() != self.points.len() {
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
        Ok(())
    }

    /// Attaches per-point opacities; see [`TubeSet::set_opacity`].
    pub fn with_opacity(mut self, opacity: Vec<f32>) -> Result<TubeSet, TubeError> {
        self.set_opacity(opacity)?;
        Ok(self)
    }

    /// Replaces the per-point opacities; the length must equal the number of points (or be 0,
    /// which makes the set opaque) and every value must lie in `[0, 1]`.
    pub fn set_opacity(&mut self, opacity: Vec<f32>) -> Result<(), TubeError> {
        if !opacity.is_empty() && opacity.len() != self.points.len() {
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
        Ok(())
    }

    /// Attaches per-point material ids; see [`TubeSet::set_materials`].
    pub fn with_materials(mut self, material: Vec<u16>) -> Result<TubeSet, TubeError> {
        self.set_materials(material)?;
        Ok(self)
    }

    /// Replaces the per-point material ids; the length must equal the number of points (or be
    /// 0: every point uses material 0). Whether each id names a material is checked by the
    /// renderer, which owns the material list.
    pub fn set_materials(&mut self, material: Vec<u16>) -> Result<(), TubeError> {
        if !material.is_empty() && material.len() != self.points.len() {
            return Err(TubeError::MaterialCount {
                materials: material.len(),
                points: self.points.len(),
            });
        }
        self.material = material;
        Ok(())
    }

    /// Multiplies every radius by `factor`. A negative, NaN or infinite factor is an error
    /// naming it, as is a product that overflows to infinity; the set is then unchanged.
    pub fn scale_radii(&mut self, factor: f32) -> Result<(), TubeError> {
        if !factor.is_finite() || factor < 0.0 {
            return Err(TubeError::ScaleFactor { factor });
        }
        // Check before changing anything, so that an error leaves the set as it was.
        if let Some(i) = self
            .points
            .iter()
            .position(|p| !(p.radius * factor).is_finite())
        {
            return Err(TubeError::NonFinite {
                point: i,
                what: "radius",
            });
        }
        self.points.iter_mut().for_each(|p| p.radius *= factor);
        Ok(())
    }

    /// Replaces every radius; `radii` needs one finite, non-negative value per point. On error
    /// (naming the first bad point) the set is unchanged.
    pub fn set_radii(&mut self, radii: &[f32]) -> Result<(), TubeError> {
        if radii.len() != self.points.len() {
            return Err(TubeError::RadiusCount {
                radii: radii.len(),
                points: self.points.len(),
            });
        }
        for (i, &r) in radii.iter().enumerate() {
            validate::check_radius(i, r)?;
        }
        for (p, &r) in self.points.iter_mut().zip(radii) {
            p.radius = r;
        }
        Ok(())
    }

    /// Sets the radius of each point `i` to `f(i, old_radius)`, then validates as
    /// [`TubeSet::set_radii`] does.
    pub fn map_radii(&mut self, mut f: impl FnMut(usize, f32) -> f32) -> Result<(), TubeError> {
        let radii: Vec<f32> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| f(i, p.radius))
            .collect();
        self.set_radii(&radii)
    }

    /// Replaces each sphere by `f(sphere)` (a transform: scale, rotation, translation). Every
    /// result must have a finite centre and a finite, non-negative radius; on error (naming the
    /// first bad point) the set is unchanged. The links are untouched.
    pub fn map_points(&mut self, f: impl FnMut(Sphere) -> Sphere) -> Result<(), TubeError> {
        let points: Vec<Sphere> = self.points.iter().copied().map(f).collect();
        for (i, s) in points.iter().enumerate() {
            validate::check_sphere(i, s)?;
        }
        self.points = points;
        Ok(())
    }

    /// Concatenates several sets into one, in order; see [`TubeSet::append`].
    pub fn merge(sets: Vec<TubeSet>, fill_color: [f32; 3]) -> Result<TubeSet, TubeError> {
        let total: u64 = sets.iter().map(|s| s.len() as u64).sum();
        check_point_count(total)?;
        let mut out = TubeSet::default();
        for set in sets {
            out.append(set, fill_color)?;
        }
        Ok(out)
    }

    /// Appends `other` after this set's points: its predecessors are offset by `self.len()`,
    /// so no link crosses between the two. When only one side has colours, the other side's
    /// points get `fill_color`; likewise missing opacities become 1 (opaque) and missing
    /// material ids 0. The only new failure is the point limit ([`check_point_count`]): two
    /// valid sets concatenate to a valid set. On error `self` is unchanged.
    pub fn append(&mut self, other: TubeSet, fill_color: [f32; 3]) -> Result<(), TubeError> {
        check_point_count(self.len() as u64 + other.len() as u64)?;
        // In range: the total was checked against the u32 limit above.
        let offset = self.points.len() as u32;
        let (n, m) = (self.len(), other.len());
        self.parent.extend(other.parent.iter().map(|&p| {
            if p == NO_PARENT {
                NO_PARENT
            } else {
                p + offset
            }
        }));
        self.points.extend_from_slice(&other.points);
        concat(&mut self.colors, n, &other.colors, m, fill_color);
        concat(&mut self.opacity, n, &other.opacity, m, 1.0);
        concat(&mut self.material, n, &other.material, m, 0);
        Ok(())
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

/// Concatenates two optional per-point lists (`a` for `n` points, `b` for `m`): empty when both
/// are, else each missing side filled with `default`.
fn concat<T: Copy>(a: &mut Vec<T>, n: usize, b: &[T], m: usize, default: T) {
    if a.is_empty() && b.is_empty() {
        return;
    }
    a.resize(n, default);
    if b.is_empty() {
        a.resize(n + m, default);
    } else {
        a.extend_from_slice(b);
    }
}

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
