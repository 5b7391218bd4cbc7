use gtubes_math::{Aabb, Sphere};

use crate::{TubeSet, NO_PARENT};

/// What the link between two spheres is (the paper's §3.2.2 case split).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkKind {
    /// Equal radii: a cylinder.
    Cylinder,
    /// Different radii: the cone stump tangent to both spheres.
    Cone,
    /// One sphere contains the other (including zero-length links): the link is the bigger sphere.
    Degenerate,
}

impl LinkKind {
    /// Classifies the convex hull of `a` and `b`. The tangent cone exists only while the centre
    /// distance exceeds the radius difference (`L^2 - dr^2 > 0`).
    pub fn of(a: &Sphere, b: &Sphere) -> LinkKind {
        let l2 = (b.center - a.center).length_squared();
        let dr = b.radius - a.radius;
        if l2 <= dr * dr || l2 == 0.0 {
            LinkKind::Degenerate
        } else if dr == 0.0 {
            LinkKind::Cylinder
        } else {
            LinkKind::Cone
        }
    }
}

/// Counts and bounds of a tube set, as `gtubes info` prints them.
#[derive(Clone, Debug, PartialEq)]
pub struct TubeStats {
    /// Control points.
    pub points: usize,
    /// Points with a predecessor.
    pub links: usize,
    /// Links with equal radii.
    pub cylinders: usize,
    /// Links with different radii and a tangent cone.
    pub cones: usize,
    /// Links where one sphere contains the other.
    pub degenerate: usize,
    /// Points without a predecessor: lines or trees.
    pub roots: usize,
    /// Points with two or more successors.
    pub bifurcations: usize,
    /// Bounds of all spheres.
    pub bounds: Aabb,
    /// Smallest radius (0 for an empty set).
    pub radius_min: f32,
    /// Largest radius (0 for an empty set).
    pub radius_max: f32,
}

impl TubeStats {
    /// The figures of the arrays of a valid set (predecessors in range), borrowed: those of a
    /// memory-mapped file: [`TubeSet::stats`] of the set they make. `consumed` is called after
    /// each run of [`STATS_RUN`] points (a mapped file then drops the pages it has read from
    /// the process). Memory: 1 byte per point.
    pub fn of(points: &[Sphere], parent: &[u32], consumed: impl FnMut()) -> TubeStats {
        compute_arrays(points, parent, consumed)
    }
}

/// Points per run of [`TubeStats::of`].
pub const STATS_RUN: usize = 1 << 24;

pub(crate) fn compute(set: &TubeSet) -> TubeStats {
    compute_arrays(&set.points, &set.parent, || {})
}

fn compute_arrays(points: &[Sphere], parent: &[u32], mut consumed: impl FnMut()) -> TubeStats {
    let n = points.len();
    let mut children = vec![0u8; n];
    let (mut cyl, mut cone, mut deg, mut roots) = (0, 0, 0, 0);
    let mut bounds = Aabb::EMPTY;
    let (mut rmin, mut rmax) = (f32::INFINITY, f32::NEG_INFINITY);
    for (i, s) in points.iter().enumerate() {
        if i > 0 && i % STATS_RUN == 0 {
            consumed();
        }
        bounds = bounds.union(&Aabb::sphere(s.center, s.radius));
        rmin = rmin.min(s.radius);
        rmax = rmax.max(s.radius);
        let p = parent[i];
        if p == NO_PARENT {
            roots += 1;
            continue;
        }
        let c = &mut children[p as usize];
        *c = c.saturating_add(1);
        match LinkKind::of(s, &points[p as usize]) {
            LinkKind::Cylinder => cyl += 1,
            LinkKind::Cone => cone += 1,
            LinkKind::Degenerate => deg += 1,
        }
    }
    consumed();
    if n == 0 {
        (rmin, rmax) = (0.0, 0.0);
    }
    TubeStats {
        points: n,
        links: n - roots,
        cylinders: cyl,
        cones: cone,
        degenerate: deg,
        roots,
        bifurcations: children.iter().filter(|&&c| c >= 2).count(),
        bounds,
        radius_min: rmin,
        radius_max: rmax,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Vec3;

    #[test]
    fn y_branch_counts() {
        let p = |x, y, r| Sphere::new(Vec3::new(x, y, 0.0), r);
        // root, trunk, two branches from the trunk end, one point inside its predecessor
        let pts = vec![
            p(0., 0., 1.),
            p(0., 5., 1.),
            p(-3., 8., 0.5),
            p(3., 8., 0.7),
            p(3., 8.1, 0.2),
        ];
        let set = TubeSet::new(pts, &[-1, 0, 1, 1, 3]).unwrap();
        let s = set.stats();
        assert_eq!((s.points, s.links, s.roots, s.bifurcations), (5, 4, 1, 1));
        assert_eq!((s.cylinders, s.cones, s.degenerate), (1, 2, 1));
        assert_eq!((s.radius_min, s.radius_max), (0.2, 1.0));
        assert_eq!(s.bounds.min, Vec3::new(-3.5, -1.0, -1.0));
    }
}
