//! intersect_link (plus sphere b's own primitive) against the hull-distance oracle.
//!
//! The signed distance to a convex body is a convex function of space, so along a ray it is
//! convex in `t`: golden-section search finds its minimum exactly. A clearly positive minimum
//! means a miss, a clearly negative one a hit whose first root bisection pins down. Rays that
//! only graze (|minimum| within the band) are ambiguous in f32 and are skipped, and counted.

use crate::common::*;
use gtubes_geom::{hull_distance, intersect_link};
use std::collections::HashMap;

#[test]
fn closest_hit_matches_hull_oracle() {
    let mut rng = Rng::new(1);
    let (mut hits, mut misses, mut skipped) = (0, 0, 0);
    let mut kinds: HashMap<Kind, usize> = HashMap::new();
    for _ in 0..600 {
        let (a, b, kind) = random_link(&mut rng);
        *kinds.entry(kind).or_default() += 1;
        let s = size(a, b);
        for _ in 0..12 {
            let (org, dir) = random_ray(&mut rng, a, b);
            let d = |t: f32| hull_distance(org + t * dir, a, b);
            let far = (org - a.center).length() + 3.0 * s;
            let (t_star, d_min) = convex_min(d, 0.0, far);
            let got = combined_hit(org, dir, a, b, 0.0);
            let band = 1e-3 * s;
            if d_min.abs() <= band {
                skipped += 1;
                continue;
            }
            if d_min > band {
                assert!(
                    got.is_none(),
                    "{kind:?} {a:?} {b:?} org {org} dir {dir}: ghost hit {got:?}"
                );
                misses += 1;
                continue;
            }
            let t_ref = bisect(d, 0.0, t_star);
            let (t, _) = got.unwrap_or_else(|| {
                panic!("{kind:?} {a:?} {b:?} org {org} dir {dir}: lost hit at {t_ref}")
            });
            assert!(
                (t - t_ref).abs() <= 2e-3 * s,
                "{kind:?} {a:?} {b:?} org {org} dir {dir}: t {t} vs oracle {t_ref}"
            );
            let res = d(t);
            assert!(
                res.abs() <= 1e-4 * s,
                "{kind:?}: hit {t} is {res} off the hull"
            );
            hits += 1;
        }
    }
    // The test must exercise both outcomes and every kind; grazing skips must stay rare.
    assert!(hits > 3000 && misses > 500, "hits {hits} misses {misses}");
    assert!(skipped * 20 < hits + misses, "skipped {skipped}");
    assert_eq!(kinds.len(), 6, "{kinds:?}");
}

#[test]
fn hits_respect_t_range_and_inside_origins_exit() {
    let mut rng = Rng::new(2);
    let mut inside = 0;
    for _ in 0..400 {
        let (a, b, _) = random_link(&mut rng);
        let s = size(a, b);
        for _ in 0..8 {
            let (org, dir) = random_ray(&mut rng, a, b);
            let Some(first) = intersect_link(org, dir, a, Some(b), 0.0, f32::INFINITY) else {
                continue;
            };
            // A window that excludes the first hit never reports it.
            let later = intersect_link(org, dir, a, Some(b), first.t, f32::INFINITY);
            assert!(later.is_none_or(|h| h.t > first.t));
            assert!(intersect_link(org, dir, a, Some(b), 0.0, first.t).is_none());

            // From a point inside the hull, the nearest surface crossing comes no later than the
            // hull exit (it may be an interior surface, which is the CSG's job to remove).
            let p = org + (first.t + 1e-2 * s) * dir;
            if hull_distance(p, a, b) >= -1e-3 * s {
                continue;
            }
            let d = |t: f32| -hull_distance(p + t * dir, a, b);
            let t_exit = bisect(d, 0.0, 3.0 * s);
            let got = combined_hit(p, dir, a, b, 0.0).expect("inside origin must hit a surface");
            assert!(
                got.0 <= t_exit + 1e-3 * s,
                "inside: {} vs exit {t_exit}",
                got.0
            );
            inside += 1;
        }
    }
    assert!(inside > 1000, "{inside}");
}
