use super::*;
use crate::{demo_neuron_typed, y_branch, NeuronParams};

fn bases() -> Vec<(TubeSet, Vec<i32>)> {
    let small = NeuronParams {
        max_points: 400,
        ..Default::default()
    };
    let (a, ta) = demo_neuron_typed(1);
    let (b, tb) = crate::neuron(&small, 2);
    let colours = vec![[0.5, 0.5, 0.5]; b.len()];
    vec![(a, ta), (b.with_colors(colours).unwrap(), tb)]
}

fn as_bases(b: &[(TubeSet, Vec<i32>)]) -> Vec<Base<'_>> {
    b.iter()
        .map(|(tubes, t)| Base {
            tubes,
            point_type: t,
        })
        .collect()
}

#[test]
fn copies_are_congruent_placed_and_linked() {
    let owned = bases();
    let bases = as_bases(&owned);
    let (count, side) = (30, 2000.0);
    let a = assemble_typed(&bases, count, side, 5).unwrap();
    assert_eq!(a.copies.len(), count);
    let total: usize = a
        .copies
        .iter()
        .map(|c| bases[c.base as usize].tubes.len())
        .sum();
    assert_eq!(a.tubes.len(), total);
    assert_eq!(a.tubes.stats().roots, count, "each neuron has one root");
    assert!(a.copies.iter().any(|c| c.base == 0) && a.copies.iter().any(|c| c.base == 1));
    assert_eq!(a.point_type.len(), total);
    assert_eq!(a.tubes.colors().len(), total);
    let mut next = 0;
    for c in &a.copies {
        let base = bases[c.base as usize];
        let n = base.tubes.len();
        assert_eq!(c.first_point as usize, next);
        next += n;
        let range = c.first_point as usize..c.first_point as usize + n;
        let copy = &a.tubes.points()[range.clone()];
        // Inside the box, anchored at the soma.
        assert!(c.position.cmpge(Vec3::ZERO).all() && c.position.cmple(Vec3::splat(side)).all());
        assert!((c.rotation.length() - 1.0).abs() < 1e-6);
        assert!(
            copy[0].center.distance(c.position) < 1e-3,
            "soma is point 0 and the anchor"
        );
        // Congruent: pairwise distances (a strided sample) and radii preserved.
        let step = (n / 40).max(1);
        for i in (0..n).step_by(step) {
            assert_eq!(copy[i].radius, base.tubes.points()[i].radius);
            assert!(
                copy[i]
                    .center
                    .distance(c.apply(base.tubes.points()[i].center))
                    < 1e-3
            );
            for j in (0..n).step_by(step * 3) {
                let d0 = base.tubes.points()[i]
                    .center
                    .distance(base.tubes.points()[j].center);
                let d1 = copy[i].center.distance(copy[j].center);
                // f32 rounding of coordinates of size up to `side`: a few ulp of that.
                let mag = copy[i].center.abs().max(copy[j].center.abs()).max_element();
                assert!(
                    (d0 - d1).abs() <= 8.0 * f32::EPSILON * (mag + d0),
                    "{d0} {d1}"
                );
            }
        }
        // Predecessors offset into the copy's own range; types and colours passed through.
        for (k, &p) in a.tubes.parent()[range.clone()].iter().enumerate() {
            let b = base.tubes.parent()[k];
            if b == NO_PARENT {
                assert_eq!(p, NO_PARENT);
            } else {
                assert_eq!(p, b + c.first_point);
                assert!(range.contains(&(p as usize)));
            }
        }
        assert_eq!(&a.point_type[range.clone()], base.point_type);
        assert_eq!(&a.tubes.colors()[range], base.tubes.colors());
    }
}

#[test]
fn deterministic_for_any_thread_count() {
    let owned = bases();
    let bases = as_bases(&owned);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| assemble_typed(&bases, 12, 800.0, 3).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.tubes.points(), b.tubes.points());
    assert_eq!(a.tubes.parent(), b.tubes.parent());
    assert_eq!(a.copies, b.copies);
    let c = assemble_typed(&bases, 12, 800.0, 4).unwrap();
    assert_ne!(a.tubes.points(), c.tubes.points());
}

#[test]
fn passthrough_only_when_every_base_has_it() {
    let (typed, types) = demo_neuron_typed(1);
    let plain = y_branch();
    let b = [
        Base {
            tubes: &typed,
            point_type: &types,
        },
        Base {
            tubes: &plain,
            point_type: &[],
        },
    ];
    let a = assemble_typed(&b, 10, 100.0, 1).unwrap();
    assert!(a.point_type.is_empty() && a.tubes.colors().is_empty());
    // y_branch has one root at the origin: it is its anchor.
    let set = assemble(std::slice::from_ref(&plain), 3, 10.0, 1).unwrap();
    assert_eq!(set.len(), 15);
    assert_eq!(set.stats().links, 12);
}

#[test]
fn rotations_are_uniform() {
    // For R uniform in SO(3), R e_z is uniform on the sphere: mean 0, E[z^2] = 1/3.
    let mut rng = Pcg32::new(11);
    let n = 20_000;
    let (mut mean, mut zz) = (Vec3::ZERO, 0.0);
    for _ in 0..n {
        let v = uniform_rotation(&mut rng) * Vec3::Z;
        mean += v;
        zz += v.z * v.z;
    }
    mean /= n as f32;
    zz /= n as f32;
    assert!(mean.length() < 0.03, "{mean}");
    assert!((zz - 1.0 / 3.0).abs() < 0.02, "{zz}");
}

#[test]
fn density_box_scales_with_the_cube_root() {
    let b = y_branch();
    let one = density_box([&b], 1, 1.0);
    // Anchor at the origin; farthest sphere reaches |(3.5, 10)| + 0.2.
    let want = 2.0 * (Vec3::new(3.5, 10.0, 0.0).length() + 0.2);
    assert!((one - want).abs() < 1e-4, "{one} {want}");
    assert!((density_box([&b], 1000, 1.0) - 10.0 * one).abs() < 1e-3);
    assert!((density_box([&b], 8, 0.5) - one).abs() < 1e-4);
    assert_eq!(density_box(std::iter::empty(), 8, 1.0), 0.0);
}

#[test]
fn errors() {
    let b = y_branch();
    assert_eq!(assemble(&[], 3, 10.0, 1).unwrap_err(), GenError::NoBases);
    assert_eq!(
        assemble(&[b.clone(), TubeSet::default()], 3, 10.0, 1).unwrap_err(),
        GenError::EmptyBase { index: 1 }
    );
    assert!(matches!(
        assemble(std::slice::from_ref(&b), 3, f32::NAN, 1).unwrap_err(),
        GenError::Parameter {
            name: "box_size",
            ..
        }
    ));
    let bad = [Base {
        tubes: &b,
        point_type: &[1, 2],
    }];
    assert!(assemble_typed(&bad, 1, 1.0, 1).is_err());
    assert!(matches!(
        assemble(std::slice::from_ref(&b), 900_000_000, 1.0, 1).unwrap_err(),
        GenError::TooManyPoints { .. }
    ));
    assert!(assemble(&[b], 0, 1.0, 1).unwrap().is_empty());
}

/// The streamed assembly, in pieces of any size, is the held one point for point, with the
/// roots in order and totals known before the first piece.
#[test]
fn streamed_pieces_concatenate_to_the_assembly() {
    let owned = bases();
    let bases = as_bases(&owned);
    let whole = assemble_typed(&bases, 25, 1500.0, 9).unwrap();
    let roots: Vec<u32> = (0..whole.tubes.len() as u32)
        .filter(|&i| whole.tubes.parent()[i as usize] == NO_PARENT)
        .collect();
    for piece_points in [1, 1000, 1 << 20] {
        let (mut pts, mut par, mut col, mut ty, mut rts) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut pieces = 0;
        let mut planned = None;
        let plan = assemble_stream::<GenError>(
            &bases,
            25,
            1500.0,
            9,
            piece_points,
            |p| {
                planned = Some((p.points, p.roots));
                Ok(())
            },
            |p| {
                pieces += 1;
                assert_eq!(p.parent.len(), p.points.len());
                pts.extend_from_slice(p.points);
                par.extend_from_slice(p.parent);
                col.extend_from_slice(p.colors);
                ty.extend_from_slice(p.point_type);
                rts.extend_from_slice(p.roots);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(
            planned,
            Some((whole.tubes.len() as u64, roots.len() as u64))
        );
        assert_eq!(plan.copies, whole.copies);
        assert_eq!(pts, whole.tubes.points());
        assert_eq!(par, whole.tubes.parent());
        assert_eq!(col, whole.tubes.colors());
        assert_eq!(ty, whole.point_type);
        assert_eq!(rts, roots);
        match piece_points {
            1 => assert_eq!(pieces, 25, "one copy a piece"),
            1000 => assert!((2..=25).contains(&pieces), "{pieces} pieces"),
            _ => assert_eq!(pieces, 1, "all in one piece"),
        }
    }
    // A failing sink stops the stream with its error.
    let e = assemble_stream::<GenError>(
        &bases,
        5,
        10.0,
        1,
        1,
        |_| Ok(()),
        |_| Err(GenError::NoBases),
    )
    .unwrap_err();
    assert!(matches!(e, GenError::NoBases));
}
