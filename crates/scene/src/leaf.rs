//! The hot join: BVH traversal calling the combined-link intersector on contiguous leaf runs.
//! Monomorphised closures, no `dyn`, no allocation.
//!
//! A leaf (at most 8 links) is tested in groups of 4 with the SIMD kernel `intersect_links4`,
//! the second group bounded by the first's hit. Each lane needs its sphere and its parent's:
//! the leaf's own spheres are contiguous and are read in place, the parents are gathered. The
//! wide kernel returns exactly what the scalar `intersect_link` loop returned (`gtubes-geom`
//! `wide.rs`), so images do not change.
//!
//! Measured on `streamvar_1m` (1024², 2 threads, medians of 5, same build with a temporary
//! switch): 0.480 CPU s per frame with the scalar loop, 0.407 s with the 4-lane kernel; its
//! cost, gather included, is ~0.065 s of that (run twice per leaf to measure), the rest is
//! traversal. Details and the dropped 8-lane AVX variant: `gtubes-geom` `wide.rs`.
//!
//! `Scene::closest` builds the hit record (normal, `u`, colour) once, for the winner only.

use gtubes_bvh::PACKET;
use gtubes_geom::{intersect_link, intersect_links4, occludes_links4, Surface};
use gtubes_math::{Ray, Sphere, Vec3};
use gtubes_tubes::NO_PARENT;

use crate::Scene;

/// Lanes `first..first + count` (`count <= N`) as the wide kernels take them: own spheres,
/// parent spheres, the `has_b` mask (lanes with a parent) and the `valid` mask.
///
/// Parents are gathered branch-free: a root reads its own sphere (a valid address) and clears
/// its `has_b` bit. Own spheres beyond the leaf are read in place from the next leaf when the
/// array has them (masked off by `valid`), so only the very last leaf of the array is copied,
/// into `pad`.
#[inline(always)]
pub(crate) fn gather<'a, const N: usize>(
    s: &'a Scene,
    first: u32,
    count: u32,
    pad: &'a mut [Sphere; N],
) -> (&'a [Sphere; N], [Sphere; N], u32, u32) {
    let (first, count) = (first as usize, count as usize);
    debug_assert!((1..=N).contains(&count));
    let mut b = [Sphere::default(); N];
    let mut has_b = 0u32;
    for (i, bi) in b.iter_mut().enumerate().take(count) {
        let slot = first + i;
        let p = s.parent[slot];
        let root = p == NO_PARENT;
        *bi = s.spheres[if root { slot } else { p as usize }];
        has_b |= (!root as u32) << i;
    }
    let valid = (1u32 << count) - 1;
    let a = match s.spheres.get(first..first + N) {
        Some(run) => run.try_into().expect("N spheres"),
        None => {
            pad[..count].copy_from_slice(&s.spheres[first..first + count]);
            &*pad
        }
    };
    (a, b, has_b, valid)
}

/// Returns (slot, t, surface) of the nearest hit.
#[inline]
pub(crate) fn closest(s: &Scene, ray: &Ray, t_min: f32, t_max: f32) -> Option<(u32, f32, Surface)> {
    let mut best: Option<(u32, f32, Surface)> = None;
    let (o, d) = (ray.origin, ray.dir);
    s.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
        let mut pad = [Sphere::default(); 4];
        for k in (0..count).step_by(4) {
            let g = first + k;
            let (a, b, has_b, valid) = gather(s, g, (count - k).min(4), &mut pad);
            if let Some((lane, h)) = intersect_links4(o, d, a, &b, has_b, valid, t_min, *t_far) {
                *t_far = h.t;
                best = Some((g + lane as u32, h.t, h.surface));
            }
        }
    });
    best
}

/// [`closest`] for the rays `lanes` of a packet, through the packet traversal: each leaf is
/// gathered once and tested for every active ray with the same kernel calls, in the same order
/// (group of 4, then the second group bounded by the first's hit), as the single-ray leaf.
#[inline]
pub(crate) fn closest_packet(
    s: &Scene,
    rays: &[Ray; PACKET],
    lanes: u32,
    t_min: f32,
    t_max: f32,
) -> [Option<(u32, f32, Surface)>; PACKET] {
    let mut best = [None; PACKET];
    let mut tm = [t_max; PACKET];
    s.bvh
        .closest_packet(rays, lanes, t_min, &mut tm, |lanes, first, count, t_far| {
            let (mut pad0, mut pad1) = ([Sphere::default(); 4], [Sphere::default(); 4]);
            let g0 = gather(s, first, count.min(4), &mut pad0);
            let g1 = (count > 4).then(|| gather(s, first + 4, count - 4, &mut pad1));
            let mut m = lanes;
            while m != 0 {
                let i = m.trailing_zeros() as usize;
                m &= m - 1;
                let groups = (&g0, g1.as_ref());
                ray_leaf(&rays[i], groups, first, t_min, &mut t_far[i], &mut best[i]);
            }
        });
    best
}

/// A leaf's one or two gathered groups of four links (from [`gather`]).
type Group<'a> = (&'a [Sphere; 4], [Sphere; 4], u32, u32);

/// One ray of a packet against a leaf's groups `(g0, g1)` starting at slot `first`: the nearest
/// hit below `*t_far` lowers it and is recorded in `best`, as the single-ray leaf does.
#[inline(always)]
fn ray_leaf(
    ray: &Ray,
    (g0, g1): (&Group, Option<&Group>),
    first: u32,
    t_min: f32,
    t_far: &mut f32,
    best: &mut Option<(u32, f32, Surface)>,
) {
    let (o, d) = (ray.origin, ray.dir);
    // One call of the kernel in a loop (not a closure called twice), so that it is inlined
    // into the packet walk's leaf and compiled with its target features.
    for (k, g) in [Some(g0), g1].into_iter().enumerate() {
        let Some((a, b, has_b, valid)) = g else {
            break;
        };
        if let Some((lane, h)) = intersect_links4(o, d, a, b, *has_b, *valid, t_min, *t_far) {
            *t_far = h.t;
            *best = Some((first + 4 * k as u32 + lane as u32, h.t, h.surface));
        }
    }
}

/// [`closest_packet`] for `K` packets traced as one ([`gtubes_bvh::Bvh::closest_packets`]): each
/// leaf gathered once for all its active rays, each ray tested as the single-ray leaf tests it.
#[inline]
pub(crate) fn closest_packets<const K: usize>(
    s: &Scene,
    rays: &[[Ray; PACKET]; K],
    lanes: u64,
    t_min: f32,
    t_max: f32,
) -> [[Option<(u32, f32, Surface)>; PACKET]; K] {
    let mut best = [[None; PACKET]; K];
    let mut tm = [[t_max; PACKET]; K];
    s.bvh
        .closest_packets(rays, lanes, t_min, &mut tm, |lanes, first, count, t_far| {
            let (mut pad0, mut pad1) = ([Sphere::default(); 4], [Sphere::default(); 4]);
            let g0 = gather(s, first, count.min(4), &mut pad0);
            let g1 = (count > 4).then(|| gather(s, first + 4, count - 4, &mut pad1));
            let mut m = lanes;
            while m != 0 {
                let i = m.trailing_zeros() as usize;
                m &= m - 1;
                let (r, l) = (i / PACKET, i % PACKET);
                let groups = (&g0, g1.as_ref());
                ray_leaf(
                    &rays[r][l],
                    groups,
                    first,
                    t_min,
                    &mut t_far[r][l],
                    &mut best[r][l],
                );
            }
        });
    best
}

#[inline]
pub(crate) fn occluded(s: &Scene, ray: &Ray, t_min: f32, t_max: f32) -> bool {
    let (o, d) = (ray.origin, ray.dir);
    s.bvh.any(ray, t_min, t_max, |first, count, t_far| {
        let mut pad = [Sphere::default(); 4];
        (0..count).step_by(4).any(|k| {
            let (a, b, has_b, valid) = gather(s, first + k, (count - k).min(4), &mut pad);
            occludes_links4(o, d, a, &b, has_b, valid, t_min, t_far)
        })
    })
}

/// [`occluded`] for a ray leaving the piece `(slot, surface)` outward, hits on that piece not
/// counted: the lane of the link `slot` is masked out of its group and the link's other
/// surfaces are tested on their own ([`other_piece_hit`]).
#[inline]
pub(crate) fn occluded_leaving(
    s: &Scene,
    ray: &Ray,
    t_max: f32,
    slot: u32,
    surface: Surface,
) -> bool {
    let (o, d) = (ray.origin, ray.dir);
    s.bvh.any(ray, 0.0, t_max, |first, count, t_far| {
        let mut pad = [Sphere::default(); 4];
        (0..count).step_by(4).any(|k| {
            let g = first + k;
            let n = (count - k).min(4);
            let group = gather(s, g, n, &mut pad);
            group_occludes_leaving(o, d, group, g, n, slot, surface, t_far)
        })
    })
}

/// [`occluded_leaving`] for the rays `lanes` of a packet (bit `i` for `rays[i]`, with its own
/// `t_max[i]` and piece `from[i]`), through the packet traversal: a ray that finds an occluder
/// has its `t_max` set to −∞, which ends its part of the walk. Returns the occluded lanes.
#[inline]
pub(crate) fn occluded_leaving_packet(
    s: &Scene,
    rays: &[Ray; PACKET],
    lanes: u32,
    t_max: &[f32; PACKET],
    from: &[(u32, Surface); PACKET],
) -> u32 {
    let mut hit = 0u32;
    let mut tm = *t_max;
    s.bvh
        .closest_packet(rays, lanes, 0.0, &mut tm, |lanes, first, count, t_far| {
            let (mut pad0, mut pad1) = ([Sphere::default(); 4], [Sphere::default(); 4]);
            let n0 = count.min(4);
            let g0 = gather(s, first, n0, &mut pad0);
            let g1 = (count > 4).then(|| gather(s, first + 4, count - 4, &mut pad1));
            let mut m = lanes;
            while m != 0 {
                let i = m.trailing_zeros() as usize;
                m &= m - 1;
                let (o, d) = (rays[i].origin, rays[i].dir);
                let (slot, surface) = from[i];
                let found = group_occludes_leaving(o, d, g0, first, n0, slot, surface, t_far[i])
                    || g1.is_some_and(|g| {
                        group_occludes_leaving(
                            o,
                            d,
                            g,
                            first + 4,
                            count - 4,
                            slot,
                            surface,
                            t_far[i],
                        )
                    });
                if found {
                    t_far[i] = f32::NEG_INFINITY;
                    hit |= 1 << i;
                }
            }
        });
    hit
}

/// Whether a gathered group of `n` links from slot `g` occludes the ray before `t_far`, hits on
/// the piece `(slot, surface)` not counted.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn group_occludes_leaving(
    o: Vec3,
    d: Vec3,
    (a, b, has_b, valid): (&[Sphere; 4], [Sphere; 4], u32, u32),
    g: u32,
    n: u32,
    slot: u32,
    surface: Surface,
    t_far: f32,
) -> bool {
    let mut valid = valid;
    let own = slot.wrapping_sub(g);
    if own < n {
        valid &= !(1 << own);
        if other_piece_hit(o, d, a, &b, has_b, own, surface, t_far) {
            return true;
        }
    }
    valid != 0 && occludes_links4(o, d, a, &b, has_b, valid, 0.0, t_far)
}

/// True when the link of lane `lane` of a gathered group (`a`, `b`, `has_b` as the wide
/// kernels take them) has a hit with `0 < t < t_far` on a surface other than `surface`, found
/// as the closest-hit walk finds it: nearest hits in turn, those on `surface` stepped over (a
/// line meets a sphere or a stump's lateral surface at most twice).
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn other_piece_hit(
    o: Vec3,
    d: Vec3,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    lane: u32,
    surface: Surface,
    t_far: f32,
) -> bool {
    let (a, b) = (
        a[lane as usize],
        (has_b >> lane & 1 == 1).then(|| b[lane as usize]),
    );
    let mut t0 = 0.0;
    for _ in 0..4 {
        match intersect_link(o, d, a, b, t0, t_far) {
            None => return false,
            Some(h) if h.surface == surface => t0 = h.t,
            Some(_) => return true,
        }
    }
    false
}

/// Leaves and link tests of a closest-hit query, with the scalar kernel (counts, not speed).
pub(crate) fn count_work(s: &Scene, ray: &Ray) -> (u32, u32, bool) {
    let (mut leaves, mut tests, mut hit) = (0, 0, false);
    s.bvh
        .closest(ray, 0.0, f32::INFINITY, |first, count, t_far| {
            leaves += 1;
            tests += count;
            for slot in first..first + count {
                if let Some(h) = intersect_link(
                    ray.origin,
                    ray.dir,
                    s.spheres[slot as usize],
                    s.parent_of(slot),
                    0.0,
                    *t_far,
                ) {
                    *t_far = h.t;
                    hit = true;
                }
            }
        });
    (leaves, tests, hit)
}
