use gtubes_math::Sphere;
use rayon::prelude::*;

use crate::{check_point_count, NO_PARENT};

/// Why a list of control points is not a valid tube set. Each variant names the point (its
/// 0-based index in the list); the formats layer maps indices back to file lines.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TubeError {
    /// A coordinate, radius or colour is NaN or infinite.
    #[error("point {point}: {what} is NaN or infinite")]
    NonFinite {
        /// Offending point.
        point: usize,
        /// "position", "radius" or "colour".
        what: &'static str,
    },
    /// A radius below zero.
    #[error("point {point}: negative radius {radius}")]
    NegativeRadius {
        /// Offending point.
        point: usize,
        /// The radius given.
        radius: f32,
    },
    /// A predecessor index outside `0..points`.
    #[error("point {point}: predecessor {parent} is out of range (there are {points} points)")]
    ParentOutOfRange {
        /// Offending point.
        point: usize,
        /// The predecessor given.
        parent: i64,
        /// Number of points.
        points: usize,
    },
    /// The predecessor chain from this point comes back to itself.
    #[error("point {point}: predecessor chain forms a cycle")]
    Cycle {
        /// A point on the cycle.
        point: usize,
    },
    /// The parent list does not have one entry per point.
    #[error("{parents} predecessors given for {points} points")]
    ParentCount {
        /// Length of the parent list.
        parents: usize,
        /// Number of points.
        points: usize,
    },
    /// The colour list does not have one entry per point.
    #[error("{colors} colours given for {points} points")]
    ColorCount {
        /// Length of the colour list.
        colors: usize,
        /// Number of points.
        points: usize,
    },
    /// The opacity list does not have one entry per point.
    #[error("{values} opacities given for {points} points")]
    OpacityCount {
        /// Length of the opacity list.
        values: usize,
        /// Number of points.
        points: usize,
    },
    /// An opacity outside `[0, 1]` (or NaN).
    #[error("point {point}: opacity {value} is outside [0, 1]")]
    Opacity {
        /// Index of the point.
        point: usize,
        /// The value given.
        value: f32,
    },
    /// The material id list does not have one entry per point.
    #[error("{materials} material ids given for {points} points")]
    MaterialCount {
        /// Length of the material id list.
        materials: usize,
        /// Number of points.
        points: usize,
    },
    /// More points than the 32-bit indices can address (see [`crate::check_point_count`]).
    #[error("{points} points exceed the limit of {} points", crate::MAX_POINTS)]
    TooMany {
        /// Number of points.
        points: u64,
    },
    /// A radius scale factor that is negative, NaN or infinite.
    #[error("radius scale factor {factor} is not a finite number >= 0")]
    ScaleFactor {
        /// The factor given.
        factor: f32,
    },
    /// The radius list does not have one entry per point.
    #[error("{radii} radii given for {points} points")]
    RadiusCount {
        /// Length of the radius list.
        radii: usize,
        /// Number of points.
        points: usize,
    },
}

/// Checks one radius: finite and not negative.
pub(crate) fn check_radius(point: usize, radius: f32) -> Result<(), TubeError> {
    if !radius.is_finite() {
        return Err(TubeError::NonFinite {
            point,
            what: "radius",
        });
    }
    if radius < 0.0 {
        return Err(TubeError::NegativeRadius { point, radius });
    }
    Ok(())
}

/// Checks one sphere: finite centre, finite radius `>= 0`.
pub(crate) fn check_sphere(point: usize, s: &Sphere) -> Result<(), TubeError> {
    if !s.center.is_finite() {
        return Err(TubeError::NonFinite {
            point,
            what: "position",
        });
    }
    check_radius(point, s.radius)
}

/// In parallel; the error is the one a serial loop gives (the first bad point).
fn check_points(points: &[Sphere]) -> Result<(), TubeError> {
    check_point_count(points.len() as u64)?;
    check_spheres(points, 0)
}

/// Checks a run of spheres that starts at point `first` of a set: finite centres, finite radii
/// `>= 0`. The error names the first bad point (`first` + its place in the run), as
/// [`crate::TubeSet::new`] would. With [`check_predecessors`] and [`check_acyclic`] this is the
/// validation of [`crate::TubeSet::from_indices`] for arrays a caller borrows (a memory-mapped
/// file) and checks in pieces, so it never needs them all resident at once.
pub fn check_spheres(points: &[Sphere], first: usize) -> Result<(), TubeError> {
    match first_in_pieces(points, |_, s| check_sphere(0, s).is_err()) {
        Some(i) => check_sphere(first + i, &points[i]),
        None => Ok(()),
    }
}

/// Checks a run of predecessors that starts at point `first` of a set of `points` points: each
/// [`NO_PARENT`] or below `points`. The error names the first point out of range.
pub fn check_predecessors(parent: &[u32], first: usize, points: usize) -> Result<(), TubeError> {
    match first_in_pieces(parent, |_, &p| p != NO_PARENT && p as usize >= points) {
        Some(i) => Err(TubeError::ParentOutOfRange {
            point: first + i,
            parent: i64::from(parent[i]),
            points,
        }),
        None => Ok(()),
    }
}

/// True when every predecessor of a run that starts at point `first` comes before its point
/// (as in every writer's and generator's output): a set whose runs all pass has no cycle.
pub fn predecessors_precede(parent: &[u32], first: usize) -> bool {
    first_in_pieces(parent, |i, &p| p != NO_PARENT && (p as usize) >= first + i).is_none()
}

/// Checks that the predecessors (all in range) form no cycle: one byte of state per point,
/// each chain walked once.
pub fn check_acyclic(parent: &[u32]) -> Result<(), TubeError> {
    find_cycle(parent).map_or(Ok(()), |point| Err(TubeError::Cycle { point }))
}

/// Points per piece of the parallel scans: large enough that the per-piece bookkeeping of the
/// pool is nothing beside the work, small enough to spread over the cores.
const PIECE: usize = 1 << 16;

/// The first index `i` with `bad(i, &v[i])`, scanning pieces in parallel (each piece a plain
/// loop the compiler vectorises; rayon's per-item `position_first` cost more than the check).
fn first_in_pieces<T: Sync>(v: &[T], bad: impl Fn(usize, &T) -> bool + Sync) -> Option<usize> {
    v.par_chunks(PIECE)
        .enumerate()
        .filter_map(|(k, c)| {
            let base = k * PIECE;
            c.iter()
                .enumerate()
                .position(|(j, x)| bad(base + j, x))
                .map(|j| base + j)
        })
        .min()
}

pub(crate) fn validate(points: &[Sphere], parent: &[i64]) -> Result<Vec<u32>, TubeError> {
    let n = points.len();
    if parent.len() != n {
        return Err(TubeError::ParentCount {
            parents: parent.len(),
            points: n,
        });
    }
    check_points(points)?;
    let mut out = Vec::with_capacity(n);
    for (i, &p) in parent.iter().enumerate() {
        if p < 0 {
            out.push(NO_PARENT);
        } else if (p as u64) < n as u64 {
            out.push(p as u32);
        } else {
            return Err(TubeError::ParentOutOfRange {
                point: i,
                parent: p,
                points: n,
            });
        }
    }
    find_cycle(&out).map_or(Ok(out), |point| Err(TubeError::Cycle { point }))
}

/// As [`validate`], for predecessors that are already `u32` indices.
pub(crate) fn validate_indices(points: &[Sphere], parent: &[u32]) -> Result<(), TubeError> {
    let n = points.len();
    if parent.len() != n {
        return Err(TubeError::ParentCount {
            parents: parent.len(),
            points: n,
        });
    }
    check_points(points)?;
    check_predecessors(parent, 0, n)?;
    check_acyclic(parent)
}

/// Returns a point on a cycle, if any. Each point has one predecessor, so the graph is a
/// functional graph: walk each chain once, colouring points as "on the current walk" or "done";
/// meeting the current walk again is a cycle. O(n) time, one byte per point.
fn find_cycle(parent: &[u32]) -> Option<usize> {
    // Fast path: when every predecessor precedes its point (as in every writer's and
    // generator's output), following predecessors always decreases the index, so there is no
    // cycle; one streaming pass, no state array.
    if predecessors_precede(parent, 0) {
        return None;
    }
    const NEW: u8 = 0;
    const WALKING: u8 = 1;
    const DONE: u8 = 2;
    let mut state = vec![NEW; parent.len()];
    for start in 0..parent.len() {
        let mut i = start;
        while i != NO_PARENT as usize && state[i] == NEW {
            state[i] = WALKING;
            i = parent[i] as usize;
        }
        if i != NO_PARENT as usize && state[i] == WALKING {
            return Some(i);
        }
        let mut j = start;
        while j != NO_PARENT as usize && state[j] == WALKING {
            state[j] = DONE;
            j = parent[j] as usize;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TubeSet;
    use gtubes_math::Vec3;

    fn pts(n: usize) -> Vec<Sphere> {
        (0..n)
            .map(|i| Sphere::new(Vec3::new(i as f32, 0.0, 0.0), 0.5))
            .collect()
    }

    #[test]
    fn valid_tree() {
        assert!(TubeSet::new(pts(4), &[-1, 0, 0, 1]).is_ok());
        // children before parents are fine
        assert!(TubeSet::new(pts(3), &[1, 2, -1]).is_ok());
    }

    #[test]
    fn errors_name_the_point() {
        let mut p = pts(3);
        p[1].center.y = f32::NAN;
        assert_eq!(
            TubeSet::new(p, &[-1, 0, 1]).unwrap_err(),
            TubeError::NonFinite {
                point: 1,
                what: "position"
            }
        );
        let mut p = pts(3);
        p[2].radius = f32::INFINITY;
        assert_eq!(
            TubeSet::new(p, &[-1, 0, 1]).unwrap_err(),
            TubeError::NonFinite {
                point: 2,
                what: "radius"
            }
        );
        let mut p = pts(3);
        p[2].radius = -1.0;
        assert_eq!(
            TubeSet::new(p, &[-1, 0, 1]).unwrap_err(),
            TubeError::NegativeRadius {
                point: 2,
                radius: -1.0
            }
        );
        assert_eq!(
            TubeSet::new(pts(3), &[-1, 0, 3]).unwrap_err(),
            TubeError::ParentOutOfRange {
                point: 2,
                parent: 3,
                points: 3
            }
        );
        assert!(matches!(
            TubeSet::new(pts(3), &[-1, 2, 1]).unwrap_err(),
            TubeError::Cycle { point: 1 | 2 }
        ));
        assert_eq!(
            TubeSet::new(pts(2), &[-1, 1]).unwrap_err(),
            TubeError::Cycle { point: 1 }
        );
        assert_eq!(
            TubeSet::new(pts(2), &[-1]).unwrap_err(),
            TubeError::ParentCount {
                parents: 1,
                points: 2
            }
        );
    }

    #[test]
    fn material_ids_need_one_per_point() {
        let set = TubeSet::new(pts(3), &[-1, 0, 1]).unwrap();
        assert_eq!(
            set.clone().with_materials(vec![0, 1]).unwrap_err(),
            TubeError::MaterialCount {
                materials: 2,
                points: 3
            }
        );
        assert_eq!(
            set.with_materials(vec![0, 1, 1]).unwrap().material(),
            [0, 1, 1]
        );
    }

    #[test]
    fn long_chain_has_no_cycle_and_no_recursion() {
        let n = 1_000_000;
        let parent: Vec<i64> = (0..n as i64).map(|i| i - 1).collect();
        assert!(TubeSet::new(pts(n), &parent).is_ok());
        let mut parent = parent;
        parent[0] = n as i64 - 1;
        assert!(matches!(
            TubeSet::new(pts(n), &parent),
            Err(TubeError::Cycle { .. })
        ));
    }
}
