//! The line generators ([`crate::flow_lines`], [`crate::dti_bundle`]) piece by piece, for
//! output too large to hold (`gtubes generate ... -o X.gtubes` at a billion links): whole lines
//! at a time, at most about `piece_points` points a piece, predecessors and roots as indices
//! into the whole output. The pieces, concatenated, are exactly the arrays the in-memory
//! generator returns (the same per-line random streams and the same arithmetic), so a file
//! written from them is the file `gtubes_formats::save` writes of the generated set.
//!
//! A writer needs the counts before the first piece ([`GenPlan`]). The bundle knows them from
//! its parameters; flow lines stop early when they leave the domain, and the radius by speed
//! spans the range of every kept point's speed, so [`flow_lines_stream`] traces twice: a first
//! pass keeps only each line's length and the speed range (4 bytes a line), the second
//! traces again and hands out the pieces. Memory is one piece's slots whatever the line count.

use gtubes_math::Sphere;
use gtubes_tubes::NO_PARENT;
use rayon::prelude::*;

use crate::bundle::{fibre, BundleParams};
use crate::field::{Abc, DoubleGyre, Tornado, VelocityField};
use crate::flow::{apply_speed_radius, trace, Field, FlowParams, RadiusRule};
use crate::GenError;

/// What a streamed generation will hand out, known before its first piece.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GenPlan {
    /// Points in all.
    pub points: u64,
    /// Lines (roots) in all.
    pub lines: u64,
    /// Names of the per-point attributes, in the order of [`GenPiece::attributes`] (and of
    /// [`crate::Generated::attributes`]).
    pub attributes: Vec<String>,
}

/// The next whole lines of a streamed generation.
#[derive(Clone, Copy, Debug)]
pub struct GenPiece<'a> {
    /// Control points.
    pub points: &'a [Sphere],
    /// Predecessor of each point as an index into the whole output, or `NO_PARENT`.
    pub parent: &'a [u32],
    /// Indices into the whole output of the lines' first points, increasing.
    pub roots: &'a [u32],
    /// One slice per [`GenPlan::attributes`], one value per point each.
    pub attributes: &'a [&'a [f32]],
}

/// Predecessors and roots of consecutive lines of `lens` (zeros skipped) that start at the
/// output's point `first`.
fn chain(lens: &[usize], first: usize, parent: &mut Vec<u32>, roots: &mut Vec<u32>) {
    parent.clear();
    roots.clear();
    let mut at = first;
    for &n in lens.iter().filter(|&&n| n > 0) {
        roots.push(at as u32);
        parent.push(NO_PARENT);
        parent.extend((at as u32)..(at + n - 1) as u32);
        at += n;
    }
}

/// [`crate::dti_bundle`] piece by piece (see the module docs): one pass, the counts are the
/// parameters'.
pub fn dti_bundle_stream<E: From<GenError>>(
    p: &BundleParams,
    piece_points: usize,
    start: impl FnOnce(&GenPlan) -> Result<(), E>,
    mut piece: impl FnMut(&GenPiece<'_>) -> Result<(), E>,
) -> Result<GenPlan, E> {
    let n = p.check()?;
    let slot = p.points_per_line;
    let plan = GenPlan {
        points: n as u64,
        lines: p.lines as u64,
        attributes: vec!["fa".into()],
    };
    start(&plan)?;
    if n == 0 {
        return Ok(plan);
    }
    let chunk = (piece_points / slot.max(1)).max(1);
    let (mut pts, mut fa) = (Vec::new(), Vec::new());
    let (mut parent, mut roots) = (Vec::new(), Vec::new());
    for c0 in (0..p.lines).step_by(chunk) {
        let m = chunk.min(p.lines - c0);
        pts.resize(m * slot, Sphere::default());
        fa.resize(m * slot, 0f32);
        pts.par_chunks_mut(slot)
            .zip(fa.par_chunks_mut(slot))
            .enumerate()
            .for_each(|(k, (pts, fa))| fibre(p, (c0 + k) as u64, pts, fa));
        chain(&vec![slot; m], c0 * slot, &mut parent, &mut roots);
        piece(&GenPiece {
            points: &pts,
            parent: &parent,
            roots: &roots,
            attributes: &[&fa],
        })?;
    }
    Ok(plan)
}

/// [`crate::flow_lines`] piece by piece (see the module docs): two passes of tracing.
pub fn flow_lines_stream<E: From<GenError>>(
    field: Field,
    params: &FlowParams,
    piece_points: usize,
    start: impl FnOnce(&GenPlan) -> Result<(), E>,
    piece: impl FnMut(&GenPiece<'_>) -> Result<(), E>,
) -> Result<GenPlan, E> {
    match field {
        Field::Tornado => flow_stream_in(&Tornado, params, piece_points, start, piece),
        Field::Abc => flow_stream_in(&Abc::default(), params, piece_points, start, piece),
        Field::DoubleGyre => {
            flow_stream_in(&DoubleGyre::default(), params, piece_points, start, piece)
        }
    }
}

/// The slots of lines `c0..c0 + lens.len()` traced into the buffers; `lens` gets each line's
/// kept length (0: dropped, under 2 points), as `flow_lines_in` keeps them.
#[allow(clippy::too_many_arguments)]
fn trace_lines<F: VelocityField>(
    field: &F,
    params: &FlowParams,
    c0: usize,
    slot: usize,
    radius: f32,
    (pts, speed, time): (&mut [Sphere], &mut [f32], &mut [f32]),
    lens: &mut [usize],
) {
    pts.par_chunks_mut(slot)
        .zip(speed.par_chunks_mut(slot))
        .zip(time.par_chunks_mut(slot))
        .zip(lens.par_iter_mut())
        .enumerate()
        .for_each(|(k, (((pts, sp), tm), len))| {
            let n = trace(field, params, (c0 + k) as u64, pts, sp, tm, radius);
            *len = if n < 2 { 0 } else { n };
        });
}

/// Closes the gaps of the slots (as `crate::lines::compact`, without giving the memory back);
/// returns the points kept.
fn close_gaps<T: Copy>(v: &mut [T], slot: usize, lens: &[usize]) -> usize {
    let mut out = 0;
    for (l, &n) in lens.iter().enumerate() {
        v.copy_within(l * slot..l * slot + n, out);
        out += n;
    }
    out
}

fn flow_stream_in<F: VelocityField, E: From<GenError>>(
    field: &F,
    params: &FlowParams,
    piece_points: usize,
    start: impl FnOnce(&GenPlan) -> Result<(), E>,
    mut piece: impl FnMut(&GenPiece<'_>) -> Result<(), E>,
) -> Result<GenPlan, E> {
    params.check()?;
    let slot = params.steps + 1;
    let lines = params.lines;
    let chunk = (piece_points / slot).max(1);
    let radius = match params.radius {
        RadiusRule::Constant(r) => r,
        RadiusRule::BySpeed { min, .. } => min,
    };
    let cap = chunk.min(lines) * slot;
    let (mut pts, mut speed, mut time) = (
        vec![Sphere::default(); cap],
        vec![0f32; cap],
        vec![0f32; cap],
    );
    let mut lens = vec![0usize; chunk.min(lines)];
    // Pass 1: each line's kept length and the speed range of the kept points.
    let mut kept: Vec<u32> = Vec::with_capacity(lines);
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for c0 in (0..lines).step_by(chunk) {
        let m = chunk.min(lines - c0);
        let bufs = (
            &mut pts[..m * slot],
            &mut speed[..m * slot],
            &mut time[..m * slot],
        );
        trace_lines(field, params, c0, slot, radius, bufs, &mut lens[..m]);
        for (l, &n) in lens[..m].iter().enumerate() {
            for &s in &speed[l * slot..l * slot + n] {
                (lo, hi) = (lo.min(s), hi.max(s));
            }
            kept.push(n as u32);
        }
    }
    let plan = GenPlan {
        points: kept.iter().map(|&n| n as u64).sum(),
        lines: kept.iter().filter(|&&n| n > 0).count() as u64,
        attributes: vec!["speed".into(), "time".into()],
    };
    start(&plan)?;
    // Pass 2: the same lines again, handed out.
    let (mut parent, mut roots) = (Vec::new(), Vec::new());
    let mut first = 0usize;
    for c0 in (0..lines).step_by(chunk) {
        let m = chunk.min(lines - c0);
        let bufs = (
            &mut pts[..m * slot],
            &mut speed[..m * slot],
            &mut time[..m * slot],
        );
        trace_lines(field, params, c0, slot, radius, bufs, &mut lens[..m]);
        debug_assert!(lens[..m]
            .iter()
            .zip(&kept[c0..c0 + m])
            .all(|(&a, &b)| a == b as usize));
        let k = close_gaps(&mut pts, slot, &lens[..m]);
        close_gaps(&mut speed, slot, &lens[..m]);
        close_gaps(&mut time, slot, &lens[..m]);
        if let RadiusRule::BySpeed { min, max } = params.radius {
            apply_speed_radius(&mut pts[..k], &speed[..k], min, max, (lo, hi));
        }
        chain(&lens[..m], first, &mut parent, &mut roots);
        if k > 0 {
            piece(&GenPiece {
                points: &pts[..k],
                parent: &parent,
                roots: &roots,
                attributes: &[&speed[..k], &time[..k]],
            })?;
        }
        first += k;
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Generated;

    /// The pieces of a stream, concatenated.
    #[derive(Default)]
    struct Collected {
        points: Vec<Sphere>,
        parent: Vec<u32>,
        roots: Vec<u32>,
        attributes: Vec<Vec<f32>>,
        pieces: usize,
    }

    type Start<'a> = &'a mut dyn FnMut(&GenPlan) -> Result<(), GenError>;
    type Piece<'a> = &'a mut dyn FnMut(&GenPiece<'_>) -> Result<(), GenError>;

    fn collect(
        run: impl FnOnce(Start<'_>, Piece<'_>) -> Result<GenPlan, GenError>,
    ) -> (GenPlan, Collected) {
        let mut c = Collected::default();
        let mut started = None;
        let plan = run(
            &mut |p| {
                started = Some(p.clone());
                Ok(())
            },
            &mut |p| {
                c.points.extend_from_slice(p.points);
                c.parent.extend_from_slice(p.parent);
                c.roots.extend_from_slice(p.roots);
                c.attributes.resize(p.attributes.len(), Vec::new());
                for (a, v) in c.attributes.iter_mut().zip(p.attributes) {
                    a.extend_from_slice(v);
                }
                c.pieces += 1;
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(started.as_ref(), Some(&plan));
        (plan, c)
    }

    fn same(g: &Generated, (plan, c): (GenPlan, Collected)) {
        assert!(c.pieces > 3, "{} pieces", c.pieces);
        assert_eq!(plan.points as usize, g.tubes.len());
        assert_eq!(plan.lines as usize, g.lines.len());
        assert_eq!(c.points, g.tubes.points());
        assert_eq!(c.parent, g.tubes.parent());
        assert_eq!(c.roots, g.lines);
        let names: Vec<_> = g.attributes.iter().map(|(n, _)| n.clone()).collect();
        assert_eq!(plan.attributes, names);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for ((_, v), a) in g.attributes.iter().zip(&c.attributes) {
            assert_eq!(bits(v), bits(a));
        }
    }

    /// Streamed in pieces of a few lines, every field (the tornado's lines leave the domain
    /// and are shortened or dropped) and both radius rules give the in-memory arrays, bit for
    /// bit.
    #[test]
    fn streamed_flow_lines_are_the_generated_ones() {
        for field in Field::ALL {
            for radius in [None, Some(RadiusRule::Constant(0.01))] {
                let mut p = FlowParams {
                    lines: 37,
                    steps: 60,
                    ..FlowParams::new(field)
                };
                if let Some(r) = radius {
                    p.radius = r;
                }
                let g = crate::flow_lines(field, &p).unwrap();
                if field == Field::Tornado {
                    assert!(g.tubes.len() < 37 * 61, "no tornado line stopped early");
                }
                same(&g, collect(|s, k| flow_lines_stream(field, &p, 200, s, k)));
            }
        }
    }

    #[test]
    fn streamed_bundle_is_the_generated_one() {
        let p = BundleParams {
            lines: 41,
            points_per_line: 30,
            ..Default::default()
        };
        let g = crate::dti_bundle(&p).unwrap();
        same(&g, collect(|s, k| dti_bundle_stream(&p, 100, s, k)));
    }
}
