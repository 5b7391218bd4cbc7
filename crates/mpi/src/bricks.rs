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
        let region = padded(bounds);
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut boxes = Vec::with_capacity(parts);
        kd(&mut idx, &centres, region, parts, &mut boxes);
        Bricks { boxes, bounds }
    }

    /// Splits the subtrees of a scene file's BVH top ([`gtubes_scene::SceneFile::top`]: box
    /// and primitive count each) into `parts` bricks (at least 1) by k-d splits of the boxes'
    /// centres, each at the median weighted by the counts; `bounds`: the whole scene's.
    /// Deterministic: every rank computes the same bricks from the same file. Balance: a
    /// split puts at most one subtree's count off its share, so with subtrees of at most
    /// `n / (256 P)` primitives ([`Bricks::top_size`]) a brick's count of subtree
    /// primitives is within `ceil(log2 P) n / (256 P)` of `n / P`; the links kept (centres
    /// and ghosts) differ from that by the links of the subtrees that straddle a plane.
    pub fn split_weighted(top: &[gtubes_scene::TopNode], bounds: Aabb, parts: usize) -> Bricks {
        let parts = parts.max(1);
        let region = padded(bounds);
        let mut items: Vec<(Vec3, u64)> =
            top.iter().map(|t| (t.bounds.center(), t.count)).collect();
        let mut boxes = Vec::with_capacity(parts);
        kd_weighted(&mut items, region, parts, &mut boxes);
        Bricks { boxes, bounds }
    }

    /// The largest subtree [`Bricks::split_weighted`] should get for `points` primitives and
    /// `parts` bricks: `n / (256 P)` (a few thousand subtrees at most: two paths down each
    /// are read, a few nodes per subtree).
    pub fn top_size(points: usize, parts: usize) -> u64 {
        (points as u64 / (256 * parts.max(1) as u64)).max(1)
    }

    /// The tests that choose brick `k`'s primitives (its own and the ghosts of
    /// [`Bricks::ghosts_reaching`] for `reach`), for links and for the BVH nodes above them.
    pub fn keep(&self, k: usize, reach: &[Reach]) -> Keep {
        let b = self.boxes[k];
        let diag = self.bounds.extent().length();
        let hair = 1e-5 * diag + 1e-6;
        // Spawned rays start a little off the surface (and a hit lies a few ulps outside the
        // brick's interval): a generous pad.
        let wide = widen(
            b,
            1e-3 * diag + 1e-5 * b.max.abs().max(b.min.abs()).max_element(),
        );
        Keep {
            near: widen(b, hair),
            wide,
            reach: reach.to_vec(),
        }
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
        let keep = self.keep(k, reach);
        (0..set.len())
            .filter(|&i| keep.link(&link_box(set, i)))
            .map(|i| i as u32)
            .collect()
    }
}

/// Which primitives a brick keeps ([`Bricks::keep`]): a link whose box meets the brick
/// widened by a hair, or that a secondary ray from the brick can reach.
#[derive(Clone, Debug)]
pub struct Keep {
    near: Aabb,
    wide: Aabb,
    reach: Vec<Reach>,
}

impl Keep {
    /// True when the brick keeps the link of box `l`.
    pub fn link(&self, l: &Aabb) -> bool {
        meets(l, &self.near) || self.reach.iter().any(|r| r.reaches(&self.wide, l))
    }

    /// True when a box inside `b` may pass [`Keep::link`] (conservative: every box holding
    /// a kept link's passes), for walking a BVH down to the kept links.
    pub fn node(&self, b: &Aabb) -> bool {
        meets(b, &self.near) || self.reach.iter().any(|r| r.may_reach_inside(&self.wide, b))
    }
}

/// `bounds` padded by a hundredth of its diagonal: the region the bricks tile (a zero box
/// for an empty scene).
fn padded(bounds: Aabb) -> Aabb {
    if bounds.is_empty() {
        Aabb::new(Vec3::ZERO, Vec3::ZERO)
    } else {
        let pad = 0.01 * bounds.extent().length() + 1e-6;
        Aabb::new(bounds.min - Vec3::splat(pad), bounds.max + Vec3::splat(pad))
    }
}

/// The axis of `region`'s longest extent.
fn longest(region: &Aabb) -> usize {
    let e = region.extent();
    if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    }
}

/// [`kd`] for weighted centres: each split at the centre where the weight before it comes
/// nearest the left share (ties in the order of the sort, which every rank sorts alike).
fn kd_weighted(items: &mut [(Vec3, u64)], region: Aabb, parts: usize, out: &mut Vec<Aabb>) {
    if parts == 1 {
        out.push(region);
        return;
    }
    let axis = longest(&region);
    let left = parts / 2;
    items.sort_by(|a, b| {
        a.0[axis]
            .total_cmp(&b.0[axis])
            .then(a.1.cmp(&b.1))
            .then_with(|| {
                let (x, y) = (a.0.to_array(), b.0.to_array());
                x.iter()
                    .zip(&y)
                    .fold(std::cmp::Ordering::Equal, |o, (p, q)| {
                        o.then(p.total_cmp(q))
                    })
            })
    });
    let total: u64 = items.iter().map(|i| i.1).sum();
    let want = total as f64 * left as f64 / parts as f64;
    let (mut k, mut acc, mut best) = (0, 0u64, f64::INFINITY);
    for j in 0..=items.len() {
        let off = (acc as f64 - want).abs();
        if off < best {
            (k, best) = (j, off);
        }
        if j < items.len() {
            acc += items[j].1;
        }
    }
    let plane = match items.get(k) {
        Some(it) => it.0[axis].clamp(region.min[axis], region.max[axis]),
        None if k > 0 => items[k - 1].0[axis].clamp(region.min[axis], region.max[axis]),
        None => 0.5 * (region.min[axis] + region.max[axis]),
    };
    let (mut lo, mut hi) = (region, region);
    lo.max[axis] = plane;
    hi.min[axis] = plane;
    let (a, b) = items.split_at_mut(k);
    kd_weighted(a, lo, left, out);
    kd_weighted(b, hi, parts - left, out);
}

/// Splits `region` (holding the centres of `idx`) into `parts` boxes, appended to `out` in a
/// fixed order.
fn kd(idx: &mut [u32], centres: &[Vec3], region: Aabb, parts: usize, out: &mut Vec<Aabb>) {
    if parts == 1 {
        out.push(region);
        return;
    }
    let axis = longest(&region);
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

    /// A rank's part of a `.gtscene`, read through the file's BVH, is exactly the set of
    /// links meeting its widened brick (and reached by its secondary rays), found by brute
    /// force over the whole tube set; the top subtrees hold every point once; the bricks
    /// balance. In-memory and bucketed builds (whose top tree joins buckets that are not
    /// neighbours in the slots), 4- and 8-wide nodes.
    #[test]
    fn scene_file_parts_are_the_links_meeting_each_brick() {
        use gtubes_scene::{LinkInput, Scene, SceneExtras, SceneFile, SceneOptions};
        let set = gtubes_gen::demo_neuron(7);
        let n = set.len();
        let d = std::env::temp_dir().join(format!("gtubes-mpi-part-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let mut opts = SceneOptions {
            keep_input_index: true,
            ..SceneOptions::default()
        };
        let mut files = Vec::new();
        for wide8 in [false, true] {
            opts.bvh.wide8 = wide8;
            let p = d.join(format!("w{wide8}.gtscene"));
            Scene::build_with(&set, &opts)
                .save(&p, &SceneExtras::default())
                .unwrap();
            files.push(p);
        }
        let p = d.join("bucketed.gtscene");
        let none = |_: gtubes_scene::BuildStage, _: u64, _: u64| {};
        let built = Scene::build_bucketed(
            &LinkInput::from(&set),
            &opts,
            n / 9,
            &p,
            |_| SceneExtras::default(),
            &none,
        )
        .unwrap();
        assert!(built.buckets > 4, "{} buckets", built.buckets);
        files.push(p);
        let diag = Bricks::split(&set, 1).scene_bounds().extent().length();
        let axis = Vec3::new(0.3, 0.8, -0.5).normalize();
        let reaches = [
            vec![],
            vec![Reach::Within(0.1 * diag)],
            vec![Reach::Towards {
                axis,
                cos_max: 0.99,
            }],
        ];
        for p in &files {
            let f = SceneFile::open(p).unwrap();
            assert_eq!(f.points(), n);
            for parts in [1, 2, 3, 5] {
                let top = f.top(Bricks::top_size(n, parts)).unwrap();
                assert_eq!(top.iter().map(|t| t.count).sum::<u64>(), n as u64);
                let most = Bricks::top_size(n, parts);
                assert!(top.iter().all(|t| t.count <= most || t.count <= 8));
                let bricks = Bricks::split_weighted(&top, f.bounds(), parts);
                assert_eq!(bricks.len(), parts);
                for (ri, reach) in reaches.iter().enumerate() {
                    let mut home = vec![0usize; parts];
                    for (k, home) in home.iter_mut().enumerate() {
                        let keep = bricks.keep(k, reach);
                        let part = f
                            .part(|b| keep.node(b), |l| keep.link(l), &Default::default())
                            .unwrap();
                        let mut got: Vec<u32> = part
                            .slots
                            .iter()
                            .map(|&s| f.input_index(s).unwrap())
                            .collect();
                        got.sort_unstable();
                        let want: Vec<u32> = (0..n as u32)
                            .filter(|&i| keep.link(&link_box(&set, i as usize)))
                            .collect();
                        assert_eq!(got, want, "{p:?}: {parts} parts, brick {k}, reach {ri}");
                        assert_eq!(part.scene.links(), {
                            want.iter()
                                .filter(|&&i| set.parent()[i as usize] != NO_PARENT)
                                .count()
                        });
                        let b = bricks.brick(k);
                        *home = (0..n)
                            .filter(|&i| {
                                let c = link_box(&set, i).center();
                                b.min.cmple(c).all() && c.cmplt(b.max).all()
                            })
                            .count();
                    }
                    // Every link's centre lies in one brick; each brick has its share
                    // within 15% (the subtrees straddling a plane).
                    assert!(home.iter().sum::<usize>() >= n * 99 / 100);
                    for h in &home {
                        assert!(
                            h.abs_diff(n / parts) <= n * 15 / 100 / parts,
                            "{p:?}: {parts} parts: {home:?}"
                        );
                    }
                }
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
