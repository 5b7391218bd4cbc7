//! Streamlines to tubes: the shared back end of the `.trk`, `.tck`, TRX and VTK readers.
//!
//! A streamline is a polyline without radii. Each becomes a chain of control points: its
//! first point has no predecessor, every later point's predecessor is the point before it.
//! Empty streamlines have no point to be a root and are dropped (with a warning, and with
//! their per-line attribute rows, so attribute row `k` stays the `k`-th entry of
//! [`Loaded::lines`]).
//!
//! Radius: these formats carry none. Every point gets [`default_radius`], one tenth of the
//! median step length, so a file renders as thin tubes whatever its units (mm for tractography,
//! anything for flow data); [`Loaded::radius_is_default`] tells the caller to override it.

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

use crate::error::tube_point;
use crate::{Attribute, ErrorKind, FormatError, Loaded, Location, Per};

/// Streamline points collected by a reader, before they become a [`TubeSet`].
#[derive(Default)]
pub(crate) struct Lines {
    /// Every point, line after line; radius still unset.
    pub(crate) points: Vec<Sphere>,
    /// Index into `points` of each line's first point. Lines are contiguous, so line `k` is
    /// `starts[k]..starts[k + 1]` (or `..points.len()` for the last).
    pub(crate) starts: Vec<u32>,
    pub(crate) attributes: Vec<Attribute>,
    pub(crate) warnings: Vec<String>,
}

impl Lines {
    /// Reserves room for `points` points, a bound the caller derived from the file size.
    pub(crate) fn with_capacity(points: usize) -> Lines {
        Lines {
            points: Vec::with_capacity(points),
            ..Lines::default()
        }
    }

    /// Ends the current line (the points pushed since the last call) if it has any point.
    /// Returns false for an empty line.
    #[inline]
    pub(crate) fn close_line(&mut self, first: usize) -> bool {
        if self.points.len() > first {
            self.starts.push(first as u32);
            true
        } else {
            false
        }
    }

    /// Validates and builds the [`Loaded`], giving every point the default radius.
    pub(crate) fn finish(self, name: &str) -> Result<Loaded, FormatError> {
        let Lines {
            mut points,
            starts,
            attributes,
            warnings,
        } = self;
        // The one limit of gtubes-tubes, checked before anything is built from the points.
        gtubes_tubes::check_point_count(points.len() as u64).map_err(|e| {
            FormatError::new(name, Location::None, ErrorKind::TooLarge(e.to_string()))
        })?;
        for a in &attributes {
            let rows = match a.per {
                Per::Point => points.len(),
                Per::Line => starts.len(),
            };
            debug_assert_eq!(a.values.len(), rows * a.components, "attribute {}", a.name);
        }
        let radius = default_radius(&points, &starts);
        let mut parent = vec![0i64; points.len()];
        for (i, p) in parent.iter_mut().enumerate() {
            *p = i as i64 - 1;
        }
        for &s in &starts {
            parent[s as usize] = -1;
        }
        for p in &mut points {
            p.radius = radius;
        }
        let tubes = TubeSet::new(points, &parent).map_err(|e| {
            let loc = tube_point(&e).map_or(Location::None, Location::Point);
            FormatError::new(name, loc, ErrorKind::Tube(e))
        })?;
        Ok(Loaded {
            tubes,
            point_type: Vec::new(),
            warnings,
            lines: starts,
            attributes,
            radius_is_default: true,
            header: None,
        })
    }
}

/// Steps sampled for the median: enough for a stable estimate, few enough to cost nothing.
const SAMPLE: usize = 1 << 16;

/// One tenth of the median positive distance between consecutive points of a line, over an
/// evenly spaced sample of at most 65,536 steps; 1.0 when there is no positive finite step.
/// Zero-length steps (duplicate points, which real `.tck` files have) are left out so they
/// cannot drag the median to zero.
pub(crate) fn default_radius(points: &[Sphere], starts: &[u32]) -> f32 {
    let n = points.len();
    let mut is_start = vec![false; n];
    for &s in starts {
        is_start[s as usize] = true;
    }
    let steps: Vec<f32> = (1..n)
        .step_by(sample_stride(n))
        .filter(|&i| !is_start[i])
        .map(|i| points[i].center.distance(points[i - 1].center))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    median_radius(steps)
}

/// The radius [`default_radius`] gives for its sample of positive finite `steps`.
pub(crate) fn median_radius(mut steps: Vec<f32>) -> f32 {
    if steps.is_empty() {
        return 1.0;
    }
    let mid = steps.len() / 2;
    let (_, m, _) = steps.select_nth_unstable_by(mid, f32::total_cmp);
    0.1 * *m
}

/// The step between the sampled points of [`default_radius`] among `n`: it samples the steps
/// ending at points `1, 1 + stride, 1 + 2 stride, ...`.
pub(crate) fn sample_stride(n: usize) -> usize {
    (n / SAMPLE).max(1)
}

/// A point at `(x, y, z)` with the radius still to be set.
#[inline]
pub(crate) fn point(x: f32, y: f32, z: f32) -> Sphere {
    Sphere::new(Vec3::new(x, y, z), 0.0)
}

/// Keeps the rows of a per-line attribute that belong to lines with points. `kept[k]` is true
/// when input line `k` was kept.
pub(crate) fn keep_rows(values: &[f32], components: usize, kept: &[bool]) -> Vec<f32> {
    values
        .chunks_exact(components)
        .zip(kept)
        .filter(|(_, &k)| k)
        .flat_map(|(row, _)| row.iter().copied())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_and_default_radius() {
        let mut l = Lines::default();
        for k in 0..2 {
            let first = l.points.len();
            for i in 0..3 {
                l.points.push(point(i as f32 * 2.0, k as f32 * 10.0, 0.0));
            }
            assert!(l.close_line(first));
        }
        let first = l.points.len();
        assert!(!l.close_line(first));
        let loaded = l.finish("x.tck").unwrap();
        assert_eq!(loaded.lines, [0, 3]);
        assert_eq!(loaded.tubes.stats().links, 4);
        assert!(loaded.radius_is_default);
        assert!((loaded.tubes.points()[0].radius - 0.2).abs() < 1e-6);
    }

    #[test]
    fn radius_ignores_zero_steps() {
        let pts = [point(0., 0., 0.), point(0., 0., 0.), point(0., 0., 0.)];
        assert_eq!(default_radius(&pts, &[0]), 1.0);
        let pts = [point(0., 0., 0.), point(0., 0., 0.), point(0., 0., 3.)];
        assert!((default_radius(&pts, &[0]) - 0.3).abs() < 1e-6);
    }
}
