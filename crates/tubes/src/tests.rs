//! Tests of the checked methods: each rejects bad input with an error that names it and
//! leaves the set unchanged.

use gtubes_math::{Sphere, Vec3};

use crate::{check_point_count, TubeError, TubeSet, MAX_POINTS, NO_PARENT};

fn chain(n: usize) -> TubeSet {
    let pts = (0..n)
        .map(|i| Sphere::new(Vec3::new(i as f32, 0.0, 0.0), 0.5 + i as f32))
        .collect();
    let parent: Vec<i64> = (0..n as i64).map(|i| i - 1).collect();
    TubeSet::new(pts, &parent).unwrap()
}

fn radii(set: &TubeSet) -> Vec<f32> {
    set.points().iter().map(|p| p.radius).collect()
}

#[test]
fn scale_radii_multiplies_every_radius() {
    let mut set = chain(3);
    set.scale_radii(2.0).unwrap();
    assert_eq!(radii(&set), [1.0, 3.0, 5.0]);
    set.scale_radii(0.0).unwrap();
    assert_eq!(radii(&set), [0.0; 3]);
}

#[test]
fn scale_radii_rejects_bad_factors_naming_them() {
    for factor in [-1.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut set = chain(3);
        let err = set.scale_radii(factor).unwrap_err();
        assert!(
            matches!(err, TubeError::ScaleFactor { factor: f } if f.to_bits() == factor.to_bits())
        );
        assert!(err.to_string().contains(&factor.to_string()), "{err}");
        assert_eq!(radii(&set), [0.5, 1.5, 2.5], "unchanged after {factor}");
    }
}

#[test]
fn scale_radii_rejects_overflow_to_infinity() {
    let mut set = chain(3);
    assert_eq!(
        set.scale_radii(f32::MAX).unwrap_err(),
        TubeError::NonFinite {
            point: 1,
            what: "radius"
        }
    );
    assert_eq!(radii(&set), [0.5, 1.5, 2.5]);
}

#[test]
fn set_and_map_radii_validate() {
    let mut set = chain(3);
    set.set_radii(&[1.0, 2.0, 3.0]).unwrap();
    assert_eq!(radii(&set), [1.0, 2.0, 3.0]);
    assert_eq!(
        set.set_radii(&[1.0, 2.0]).unwrap_err(),
        TubeError::RadiusCount {
            radii: 2,
            points: 3
        }
    );
    assert_eq!(
        set.set_radii(&[1.0, -2.0, 3.0]).unwrap_err(),
        TubeError::NegativeRadius {
            point: 1,
            radius: -2.0
        }
    );
    assert_eq!(
        set.map_radii(|i, r| if i == 2 { f32::NAN } else { r })
            .unwrap_err(),
        TubeError::NonFinite {
            point: 2,
            what: "radius"
        }
    );
    assert_eq!(radii(&set), [1.0, 2.0, 3.0], "unchanged after errors");
    set.map_radii(|i, r| r + i as f32).unwrap();
    assert_eq!(radii(&set), [1.0, 3.0, 5.0]);
}

#[test]
fn map_points_keeps_coordinates_finite() {
    let mut set = chain(2);
    set.map_points(|s| Sphere::new(s.center + Vec3::Y, s.radius * 2.0))
        .unwrap();
    assert_eq!(set.points()[1].center, Vec3::new(1.0, 1.0, 0.0));
    assert_eq!(set.points()[1].radius, 3.0);
    let err = set
        .map_points(|s| Sphere::new(s.center * f32::MAX * 4.0, s.radius))
        .unwrap_err();
    assert_eq!(
        err,
        TubeError::NonFinite {
            point: 0,
            what: "position"
        }
    );
    assert_eq!(set.points()[1].center, Vec3::new(1.0, 1.0, 0.0));
    assert!(set
        .map_points(|s| Sphere::new(s.center, -s.radius))
        .is_err());
}

#[test]
fn setters_check_lengths_and_values() {
    let mut set = chain(2);
    assert_eq!(
        set.set_colors(vec![[1.0; 3]]).unwrap_err(),
        TubeError::ColorCount {
            colors: 1,
            points: 2
        }
    );
    assert_eq!(
        set.set_colors(vec![[1.0; 3], [0.0, f32::NAN, 0.0]])
            .unwrap_err(),
        TubeError::NonFinite {
            point: 1,
            what: "colour"
        }
    );
    set.set_colors(vec![[1.0; 3], [0.5; 3]]).unwrap();
    assert_eq!(set.colors()[1], [0.5; 3]);
    set.set_colors(Vec::new()).unwrap();
    assert!(set.colors().is_empty());
    assert_eq!(
        set.set_opacity(vec![0.5, 1.5]).unwrap_err(),
        TubeError::Opacity {
            point: 1,
            value: 1.5
        }
    );
    assert!(set.opacity().is_empty());
}

#[test]
fn from_indices_validates_like_new() {
    let pts = chain(3).points().to_vec();
    let set = TubeSet::from_indices(pts.clone(), vec![NO_PARENT, 0, 1]).unwrap();
    assert_eq!(set.parent(), [NO_PARENT, 0, 1]);
    assert_eq!(
        TubeSet::from_indices(pts.clone(), vec![NO_PARENT, 0, 7]).unwrap_err(),
        TubeError::ParentOutOfRange {
            point: 2,
            parent: 7,
            points: 3
        }
    );
    assert!(matches!(
        TubeSet::from_indices(pts, vec![2, 0, 1]).unwrap_err(),
        TubeError::Cycle { .. }
    ));
}

#[test]
fn merge_offsets_links_and_fills_missing_values() {
    let a = chain(2).with_colors(vec![[1.0, 0.0, 0.0]; 2]).unwrap();
    let b = chain(3).with_opacity(vec![0.5; 3]).unwrap();
    let c = chain(1).with_materials(vec![2]).unwrap();
    let fill = [0.1, 0.2, 0.3];
    let m = TubeSet::merge(vec![a, b, c], fill).unwrap();
    assert_eq!(m.len(), 6);
    assert_eq!(m.parent(), [NO_PARENT, 0, NO_PARENT, 2, 3, NO_PARENT]);
    assert_eq!(m.colors()[1], [1.0, 0.0, 0.0]);
    assert_eq!(&m.colors()[2..], [fill; 4]);
    assert_eq!(m.opacity(), [1.0, 1.0, 0.5, 0.5, 0.5, 1.0]);
    assert_eq!(m.material(), [0, 0, 0, 0, 0, 2]);
    assert_eq!(m.stats().links, 3);
    // Sets without optional values merge to a set without them.
    let plain = TubeSet::merge(vec![chain(2), chain(2)], fill).unwrap();
    assert!(plain.colors().is_empty() && plain.opacity().is_empty());
    assert!(TubeSet::merge(Vec::new(), fill).unwrap().is_empty());
}

#[test]
fn the_point_limit_is_u32_max_minus_one() {
    assert_eq!(MAX_POINTS, u64::from(u32::MAX) - 1);
    assert!(check_point_count(MAX_POINTS).is_ok());
    let err = check_point_count(MAX_POINTS + 1).unwrap_err();
    assert_eq!(
        err,
        TubeError::TooMany {
            points: MAX_POINTS + 1
        }
    );
    assert_eq!(
        err.to_string(),
        "4294967295 points exceed the limit of 4294967294 points"
    );
}
