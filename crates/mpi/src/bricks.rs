//! The data-parallel partition: P convex, disjoint boxes (bricks) from k-d splits of the link
//! boxes' centres, each split balanced by link count; a rank keeps the links whose box meets
//! its brick (the ghost copies of the links that cross a face are the ones kept by several).

use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};

use crate::reach::{meets, widen};
use crate::Reach;

/// The box of primitive `i` of `set` (the sphere of point `i` plus its link to the
/// predecessor), as the scene's BVH bounds it.
pub fn link_box(set: &TubeSet, i: usize) -> Aabb {
    let parent: Option<Sphere> = match set.parent()[i] {
        NO_PARENT => None,
        p => Some(set.points()[p as usize]),
    };
    gtubes_geom::link_bounds(set.points()[i], parent)
}

/// The bricks of a data-parallel render, one per rank.
#[derive(Clone, Debug, PartialEq)]
pub struct Bricks {
    boxes: Vec<Aabb>,
    bounds: Aabb,
}

impl Bricks {
    /// Splits `set`'s primitives into `parts` bricks (at least 1). Deterministic: every rank
    /// computes the same bricks from the same set. The bricks tile a box a little larger than
    /// the scene's, so every primitive's box lies inside their union.
    pub fn split(set: &TubeSet, parts: usize) -> Bricks {
        let parts = parts.max(1);
        let n = set.len();
        let mut bounds = Aabb::EMPTY;
        let centres: Vec<Vec3> = (0..n)
            .map(|i| {
                let b = link_box(set, i);
                bounds = bounds.union(&b);
                b.center()
            })
            .collect();
        let region = if bounds.is_empty() {
            Aabb::new(Vec3::ZERO, Vec3::ZERO)
        } else {
            let pad = 0.01 * bounds.extent().length() + 1e-6;
            Aabb::new(bounds.min - Vec3::splat(pad), bounds.max + Vec3::splat(pad))
        };
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut boxes = Vec::with_capacity(parts);
        kd(&mut idx, &centres, region, parts, &mut boxes);
        Bricks { boxes, bounds }
    }

    /// Number of bricks.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// True when there are none (never: [`Bricks::split`] makes at least one).
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// Brick `k`.
    pub fn brick(&self, k: usize) -> Aabb {
        self.boxes[k]
    }

    /// The box of every primitive of the set (what the whole scene's BVH bounds).
    pub fn scene_bounds(&self) -> Aabb {
        self.bounds
    }

    /// The primitives of `set` whose box meets brick `k` widened by a hair (so a hit computed
    /// in f32 on a face belongs to both sides), ascending.
    pub fn ghosts(&self, set: &TubeSet, k: usize) -> Vec<u32> {
        self.ghosts_reaching(set, k, &[])
    }

    /// [`Bricks::ghosts`] plus every primitive that a secondary ray leaving a point of brick
    /// `k` can meet, for rays bounded by `reach` (empty: none): with them the brick's scene
    /// answers those rays as the whole scene does. Conservative (a few more than needed).
    pub fn ghosts_reaching(&self, set: &TubeSet, k: usize, reach: &[Reach]) -> Vec<u32> {
        let b = self.boxes[k];
        let diag = self.bounds.extent().length();
        let hair = 1e-5 * diag + 1e-6;
        let near = widen(b, hair);
        // Spawned rays start a little off the surface (and a hit lies a few ulps outside the
        // brick's interval): a generous pad.
        let wide = widen(
            b,
            1e-3 * diag + 1e-5 * b.max.abs().max(b.min.abs()).max_element(),
        );
        (0..set.len())
            .filter(|&i| {
                let l = link_box(set, i);
                meets(&l, &near) || reach.iter().any(|r| r.reaches(&wide, &l))
            })
            .map(|i| i as u32)
            .collect()
    }
}

/// Splits `region` (holding the centres of `idx`) into `parts` boxes, appended to `out` in a
/// fixed order.
fn kd(idx: &mut [u32], centres: &[Vec3], region: Aabb, parts: usize, out: &mut Vec<Aabb>) {
    if parts == 1 {
        out.push(region);
        return;
    }
    let e = region.extent();
    let axis = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    let left = parts / 2;
    let k = idx.len() * left / parts;
    let plane = if idx.is_empty() {
        0.5 * (region.min[axis] + region.max[axis])
    } else {
        idx.select_nth_unstable_by(k, |&a, &b| {
            centres[a as usize][axis].total_cmp(&centres[b as usize][axis])
        });
        centres[idx[k] as usize][axis].clamp(region.min[axis], region.max[axis])
    };
    let (mut lo, mut hi) = (region, region);
    lo.max[axis] = plane;
    hi.min[axis] = plane;
    let (a, b) = idx.split_at_mut(k);
    kd(a, centres, lo, left, out);
    kd(b, centres, hi, parts - left, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume(b: &Aabb) -> f32 {
        let e = b.extent();
        e.x * e.y * e.z
    }

    /// The bricks tile the padded scene box without overlap, every primitive is kept by the
    /// brick holding its centre, and the counts are balanced.
    #[test]
    fn bricks_partition_and_balance() {
        let set = gtubes_gen::demo_neuron(7);
        for parts in [1, 2, 3, 5, 8] {
            let bricks = Bricks::split(&set, parts);
            assert_eq!(bricks.len(), parts);
            let mut union = Aabb::EMPTY;
            let mut total = 0.0;
            for k in 0..parts {
                union = union.union(&bricks.brick(k));
                total += volume(&bricks.brick(k));
                for j in 0..k {
                    let (a, b) = (bricks.brick(j), bricks.brick(k));
                    let lo = a.min.max(b.min);
                    let hi = a.max.min(b.max);
                    let overlap = (hi - lo).max(Vec3::ZERO);
                    assert_eq!(
                        overlap.x * overlap.y * overlap.z,
                        0.0,
                        "{parts}: {j} and {k}"
                    );
                }
            }
            assert!((total - volume(&union)).abs() <= 1e-3 * volume(&union));
            assert!(union.contains(&bricks.scene_bounds()));
            let kept: Vec<Vec<u32>> = (0..parts).map(|k| bricks.ghosts(&set, k)).collect();
            for i in 0..set.len() {
                let c = link_box(&set, i).center();
                let home = (0..parts)
                    .find(|&k| {
                        let b = bricks.brick(k);
                        b.min.cmple(c).all() && c.cmple(b.max).all()
                    })
                    .expect("a brick holds every centre");
                assert!(kept[home].binary_search(&(i as u32)).is_ok());
            }
            let sum: usize = kept.iter().map(Vec::len).sum();
            let fair = set.len() / parts;
            for k in &kept {
                assert!(k.len() >= fair * 9 / 10, "{parts}: {} < {fair}", k.len());
            }
            assert!(sum >= set.len());
        }
    }

    /// The ghosts for secondary rays hold every primitive such a ray can meet: brute force
    /// over rays from points of the brick (AO rays of a length, shadow rays along a direction
    /// and in a cone, towards a point light), against the whole set.
    #[test]
    fn ghosts_reaching_hold_what_secondary_rays_meet() {
        let set = gtubes_gen::demo_neuron(5);
        let parts = 4;
        let bricks = Bricks::split(&set, parts);
        let b = bricks.scene_bounds();
        let diag = b.extent().length();
        let axis = Vec3::new(0.3, 0.8, -0.5).normalize();
        let light = b.center() + Vec3::new(0.2, 0.9, 0.1) * diag;
        let reaches = [
            Reach::Within(0.1 * diag),
            Reach::Towards { axis, cos_max: 1.0 },
            Reach::Towards {
                axis,
                cos_max: 0.99,
            },
            Reach::Spanning(Aabb::new(light, light)),
        ];
        let whole = gtubes_scene::Scene::build(&set);
        for (ri, reach) in reaches.iter().enumerate() {
            let mut grew = 0;
            for k in 0..parts {
                let plain = bricks.ghosts(&set, k);
                let kept = bricks.ghosts_reaching(&set, k, std::slice::from_ref(reach));
                assert!(plain.iter().all(|i| kept.binary_search(i).is_ok()));
                grew += kept.len() - plain.len();
                let sub = gtubes_scene::Scene::build_subset(&set, &kept, &Default::default());
                let bk = bricks.brick(k);
                for i in 0..400u32 {
                    let f = |j: u32| {
                        ((i.wrapping_mul(2654435761).wrapping_add(j * 131)) % 1000) as f32 / 1000.0
                    };
                    let o = bk.min + (bk.max - bk.min) * Vec3::new(f(1), f(2), f(3));
                    let (dir, len) = match *reach {
                        Reach::Within(d) => {
                            let w = Vec3::new(f(4) - 0.5, f(5) - 0.5, f(6) - 0.5);
                            (w.normalize(), d)
                        }
                        Reach::Towards { axis, cos_max } => {
                            let jitter = Vec3::new(f(4) - 0.5, f(5) - 0.5, f(6) - 0.5);
                            let w = (axis + jitter * 2.0 * (1.0 - cos_max).sqrt()).normalize();
                            if w.dot(axis) < cos_max {
                                continue;
                            }
                            (w, f32::INFINITY)
                        }
                        Reach::Spanning(_) => ((light - o).normalize(), (light - o).length()),
                    };
                    let ray = gtubes_math::Ray::new(o, dir);
                    assert_eq!(
                        whole.occluded(&ray, 0.0, len),
                        sub.occluded(&ray, 0.0, len),
                        "reach {ri}, brick {k}, ray {i}"
                    );
                }
            }
            assert!(grew > 0, "reach {ri} added no ghost");
        }
    }
}
