//! Neuron assembly, the tool behind the large neuron scenes of Han et al. 2019's evaluation:
//! scenes of any size built from a few reconstructed neurons. `count` copies, each of
//! a base chosen uniformly at random, rotated uniformly at random about its anchor and moved
//! so that the anchor lies uniformly at random in the box `[0, box_size]^3`. Copies are real
//! transformed points (not instances), with predecessor indices offset per copy.
//!
//! **Anchor.** A base with exactly one root (a neuron: the soma) is anchored at that root's
//! centre; any other base at the centre of its points' bounding box.
//!
//! **Uniform rotation.** Shoemake's method (Graphics Gems III, 1992, "Uniform random
//! rotations"): for `u1, u2, u3` uniform in `[0, 1)`,
//! `q = (√(1−u1) sin 2πu2, √(1−u1) cos 2πu2, √u1 sin 2πu3, √u1 cos 2πu3)` is a unit quaternion
//! uniform on `S³`, hence a rotation uniform in SO(3) (Haar measure). A point `p` of the base
//! goes to `R(q) (p − anchor) + position`; radii are unchanged, so each copy is congruent to its
//! base.
//!
//! **Determinism.** Copy `k` draws base, position and rotation from `Pcg32::stream(seed, k)`;
//! the copies are written in parallel into one exact-size allocation, so the output does not
//! depend on the thread count.
//!
//! **Constant density.** [`density_box`] returns `factor · D · ∛count`, with `D` the mean
//! diameter of the bases' bounding spheres about their anchors: `count` copies in a box of that
//! side have `1 / (factor · D)³` copies per unit volume whatever `count` is (at `factor = 1`, on
//! average one base-sized cube per copy).

use glam::{Mat3, Quat};
use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

use crate::error::{check_points, parameter};
use crate::lines::tubes_valid_by_construction;
use crate::{GenError, Pcg32};

/// A base for [`assemble_typed`]: tubes and, optionally, their SWC point types.
#[derive(Clone, Copy, Debug)]
pub struct Base<'a> {
    /// The base's tubes (a neuron, usually).
    pub tubes: &'a TubeSet,
    /// One SWC type per point, or empty.
    pub point_type: &'a [i32],
}

/// Where one copy went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Index of the base it copies.
    pub base: u32,
    /// Index of its first point in the assembly; its points are the next `base.len()`.
    pub first_point: u32,
    /// The base's anchor (soma or bounds centre), in the base's coordinates.
    pub anchor: Vec3,
    /// The unit quaternion rotating the base about its anchor.
    pub rotation: Quat,
    /// Where the anchor went, inside `[0, box_size]^3`.
    pub position: Vec3,
}

impl Placement {
    /// Maps a point of the base to the copy: `R (p − anchor) + position`.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        Mat3::from_quat(self.rotation) * (p - self.anchor) + self.position
    }
}

/// The result of [`assemble_typed`].
#[derive(Clone, Debug, Default)]
pub struct Assembly {
    /// All copies' points, copy after copy. Colours are passed through when every base has them.
    pub tubes: TubeSet,
    /// SWC types, passed through when every base has them, else empty.
    pub point_type: Vec<i32>,
    /// One entry per copy, in point order.
    pub copies: Vec<Placement>,
}

/// `count` randomly placed, randomly rotated copies of `bases` in `[0, box_size]^3` (module notes).
///
/// ```
/// let base = gtubes_gen::demo_neuron(1);
/// let set = gtubes_gen::assemble(std::slice::from_ref(&base), 4, 500.0, 7)?;
/// assert_eq!(set.len(), 4 * base.len());
/// assert_eq!(set.stats().roots, 4);
/// # Ok::<(), gtubes_gen::GenError>(())
/// ```
pub fn assemble(
    bases: &[TubeSet],
    count: usize,
    box_size: f32,
    seed: u64,
) -> Result<TubeSet, GenError> {
    let bases: Vec<Base> = bases
        .iter()
        .map(|tubes| Base {
            tubes,
            point_type: &[],
        })
        .collect();
    Ok(assemble_typed(&bases, count, box_size, seed)?.tubes)
}

/// [`assemble`] with types passed through and the placement of every copy reported.
pub fn assemble_typed(
    bases: &[Base],
    count: usize,
    box_size: f32,
    seed: u64,
) -> Result<Assembly, GenError> {
    let (copies, total) = placements(bases, count, box_size, seed)?;
    let n = check_points(total)?;
    let (with_colors, with_types) = attributes(bases);
    // One exact allocation per array, split into per-copy slices, filled in parallel.
    let mut points = vec![Sphere::default(); n];
    let mut parent = vec![0u32; n];
    let mut colors = vec![[0f32; 3]; if with_colors { n } else { 0 }];
    let mut types = vec![0i32; if with_types { n } else { 0 }];
    fill(
        bases,
        &copies,
        0,
        &mut points,
        &mut parent,
        &mut colors,
        &mut types,
    );
    Ok(Assembly {
        tubes: tubes_valid_by_construction(points, parent, colors),
        point_type: types,
        copies,
    })
}

/// One piece of a streamed assembly ([`assemble_stream`]): the points of consecutive copies,
/// predecessors and roots as indices into the whole assembly.
#[derive(Debug)]
pub struct AssemblyPiece<'a> {
    /// Spheres.
    pub points: &'a [Sphere],
    /// Predecessors (assembly-wide indices) or [`NO_PARENT`].
    pub parent: &'a [u32],
    /// Colours, when every base has them, else empty.
    pub colors: &'a [[f32; 3]],
    /// SWC types, when every base has them, else empty.
    pub point_type: &'a [i32],
    /// Assembly-wide indices of the roots among these points.
    pub roots: &'a [u32],
}

/// What [`assemble_stream`] will produce, known before the first piece.
#[derive(Clone, Debug)]
pub struct StreamPlan {
    /// Points in all.
    pub points: u64,
    /// Roots (lines) in all.
    pub roots: u64,
    /// Whether the pieces carry colours and types.
    pub colors: bool,
    /// Whether the pieces carry SWC types.
    pub point_type: bool,
    /// One entry per copy, in point order.
    pub copies: Vec<Placement>,
}

/// [`assemble_typed`] without holding the assembly: `start` learns the totals, then `piece` is
/// given the copies in order, about `piece_points` points at a time (whole copies), each piece
/// filled in parallel; memory is one piece. The points are those [`assemble_typed`] makes, in
/// the same order. An error from either callback stops the assembly and is returned.
pub fn assemble_stream<E: From<GenError>>(
    bases: &[Base],
    count: usize,
    box_size: f32,
    seed: u64,
    piece_points: usize,
    start: impl FnOnce(&StreamPlan) -> Result<(), E>,
    mut piece: impl FnMut(&AssemblyPiece<'_>) -> Result<(), E>,
) -> Result<StreamPlan, E> {
    let (copies, total) = placements(bases, count, box_size, seed)?;
    check_points(total)?;
    let (with_colors, with_types) = attributes(bases);
    let base_roots: Vec<Vec<u32>> = bases
        .iter()
        .map(|b| {
            (0..b.tubes.len() as u32)
                .filter(|&i| b.tubes.parent()[i as usize] == NO_PARENT)
                .collect()
        })
        .collect();
    let roots = copies
        .iter()
        .map(|c| base_roots[c.base as usize].len() as u64)
        .sum();
    let plan = StreamPlan {
        points: total,
        roots,
        colors: with_colors,
        point_type: with_types,
        copies,
    };
    start(&plan)?;
    let copies = &plan.copies;
    let (mut points, mut parent, mut colors, mut types, mut rts) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut c0 = 0;
    while c0 < copies.len() {
        let (mut c1, mut m) = (c0, 0usize);
        while c1 < copies.len() && (c1 == c0 || m < piece_points) {
            m += bases[copies[c1].base as usize].tubes.len();
            c1 += 1;
        }
        let first = copies[c0].first_point;
        points.resize(m, Sphere::default());
        parent.resize(m, 0);
        colors.resize(if with_colors { m } else { 0 }, [0.0; 3]);
        types.resize(if with_types { m } else { 0 }, 0);
        fill(
            bases,
            &copies[c0..c1],
            first,
            &mut points,
            &mut parent,
            &mut colors,
            &mut types,
        );
        rts.clear();
        for c in &copies[c0..c1] {
            rts.extend(
                base_roots[c.base as usize]
                    .iter()
                    .map(|&r| r + c.first_point),
            );
        }
        piece(&AssemblyPiece {
            points: &points,
            parent: &parent,
            colors: &colors,
            point_type: &types,
            roots: &rts,
        })?;
        c0 = c1;
    }
    Ok(plan)
}

/// Whether the assembly carries colours and types (every base has them).
fn attributes(bases: &[Base]) -> (bool, bool) {
    (
        bases.iter().all(|b| !b.tubes.colors().is_empty()),
        bases.iter().all(|b| !b.point_type.is_empty()),
    )
}

/// The checked parameters' placements (O(count), serial; per-copy streams keep them
/// independent of threads) and the total point count.
fn placements(
    bases: &[Base],
    count: usize,
    box_size: f32,
    seed: u64,
) -> Result<(Vec<Placement>, u64), GenError> {
    if bases.is_empty() {
        return Err(GenError::NoBases);
    }
    if let Some(index) = bases.iter().position(|b| b.tubes.is_empty()) {
        return Err(GenError::EmptyBase { index });
    }
    if let Some(b) = bases
        .iter()
        .find(|b| !b.point_type.is_empty() && b.point_type.len() != b.tubes.len())
    {
        return Err(parameter(
            "point_type",
            b.point_type.len(),
            "must be empty or one per point",
        ));
    }
    if !(box_size.is_finite() && box_size >= 0.0) {
        return Err(parameter("box_size", box_size, "must be finite and >= 0"));
    }
    // Refuse early when even the smallest bases overflow, before any O(count) work.
    let min_len = bases.iter().map(|b| b.tubes.len()).min().unwrap_or(0) as u64;
    check_points((count as u64).saturating_mul(min_len))?;
    let anchors: Vec<Vec3> = bases.iter().map(|b| anchor(b.tubes)).collect();
    let mut total = 0u64;
    let copies: Vec<Placement> = (0..count as u64)
        .map(|k| {
            let mut rng = Pcg32::stream(seed, k);
            let base = rng.below(bases.len() as u32);
            let position = Vec3::new(
                rng.range(0.0, box_size),
                rng.range(0.0, box_size),
                rng.range(0.0, box_size),
            );
            let rotation = uniform_rotation(&mut rng);
            let first_point = total.min(u64::from(u32::MAX)) as u32;
            total += bases[base as usize].tubes.len() as u64;
            Placement {
                base,
                first_point,
                anchor: anchors[base as usize],
                rotation,
                position,
            }
        })
        .collect();
    Ok((copies, total))
}

/// Writes `copies` (consecutive, the first at assembly point `first`) into the arrays, which
/// hold exactly their points (colours and types empty when not carried), in parallel.
fn fill(
    bases: &[Base],
    copies: &[Placement],
    first: u32,
    points: &mut [Sphere],
    parent: &mut [u32],
    colors: &mut [[f32; 3]],
    types: &mut [i32],
) {
    let (with_colors, with_types) = (!colors.is_empty(), !types.is_empty());
    let mut work = Vec::with_capacity(copies.len());
    {
        let (mut p, mut q, mut c, mut t) = (points, parent, colors, types);
        for copy in copies {
            debug_assert!(copy.first_point >= first);
            let len = bases[copy.base as usize].tubes.len();
            let (p0, p1) = std::mem::take(&mut p).split_at_mut(len);
            let (q0, q1) = std::mem::take(&mut q).split_at_mut(len);
            let (c0, c1) = std::mem::take(&mut c).split_at_mut(if with_colors { len } else { 0 });
            let (t0, t1) = std::mem::take(&mut t).split_at_mut(if with_types { len } else { 0 });
            (p, q, c, t) = (p1, q1, c1, t1);
            work.push((copy, p0, q0, c0, t0));
        }
    }
    work.into_par_iter().for_each(|(copy, pts, par, col, ty)| {
        let base = bases[copy.base as usize];
        let m = Mat3::from_quat(copy.rotation);
        for (out, s) in pts.iter_mut().zip(base.tubes.points()) {
            *out = Sphere::new(m * (s.center - copy.anchor) + copy.position, s.radius);
        }
        for (out, &b) in par.iter_mut().zip(base.tubes.parent()) {
            *out = if b == NO_PARENT {
                NO_PARENT
            } else {
                b + copy.first_point
            };
        }
        col.copy_from_slice(if col.is_empty() {
            &[]
        } else {
            base.tubes.colors()
        });
        ty.copy_from_slice(if ty.is_empty() { &[] } else { base.point_type });
    });
}

/// Box side that keeps the density of `count` copies constant (module notes):
/// `factor · D · ∛count`, `D` the mean bounding-sphere diameter of the bases about their anchors.
pub fn density_box<'a>(
    bases: impl IntoIterator<Item = &'a TubeSet>,
    count: usize,
    factor: f32,
) -> f32 {
    let (mut sum, mut n) = (0f64, 0usize);
    for b in bases {
        let a = anchor(b);
        let r = b
            .points()
            .iter()
            .map(|s| s.center.distance(a) + s.radius)
            .fold(0f32, f32::max);
        sum += 2.0 * r as f64;
        n += 1;
    }
    if n == 0 {
        return 0.0;
    }
    (factor as f64 * sum / n as f64 * (count as f64).cbrt()) as f32
}

/// The soma (the only root) or, for several roots, the bounding-box centre of the points.
fn anchor(t: &TubeSet) -> Vec3 {
    let mut roots = t
        .parent()
        .iter()
        .enumerate()
        .filter(|(_, &p)| p == NO_PARENT);
    match (roots.next(), roots.next()) {
        (Some((i, _)), None) => t.points()[i].center,
        _ => {
            let (lo, hi) = t.points().iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), s| (lo.min(s.center), hi.max(s.center)),
            );
            0.5 * (lo + hi)
        }
    }
}

/// Shoemake's uniform random unit quaternion (module notes), computed in f64.
fn uniform_rotation(rng: &mut Pcg32) -> Quat {
    use std::f64::consts::TAU;
    let (u1, u2, u3) = (rng.f32() as f64, rng.f32() as f64, rng.f32() as f64);
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (s2, c2) = (TAU * u2).sin_cos();
    let (s3, c3) = (TAU * u3).sin_cos();
    Quat::from_xyzw(
        (a * s2) as f32,
        (a * c2) as f32,
        (b * s3) as f32,
        (b * c3) as f32,
    )
    .normalize()
}

#[cfg(test)]
#[path = "assemble_tests.rs"]
mod tests;
