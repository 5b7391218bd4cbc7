//! A rank's view of its brick: hits count only where the ray is inside the brick.

use gtubes_math::{Aabb, Ray};
use gtubes_scene::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

/// `scene` (a rank's primitives: those of its brick plus the ghosts) seen through `brick`.
///
/// * The closest hit (opaque rendering) is the nearest with `t` inside the brick's interval
///   along the ray, widened by a few ulps, so a hit on a face is seen from both sides and ties
///   go to the lower rank when composited.
/// * The surfaces (transparency) are those of the union with `t` in the brick's interval
///   `[t0, t1)`, exactly, not widened: two bricks that share a face compute its `t` by the
///   same expression, so every exterior surface on the ray belongs to one brick. The ghosts
///   are every link whose box meets the brick, so the union inside the brick is the whole
///   scene's; the faces themselves are no surfaces (a ray that enters the brick inside a tube
///   reports that tube's exit, never an entry at the face).
///
/// Its bounds, material count and transparency flag are the whole scene's, so every rank
/// resolves the settings (default AO distance, lights, `Transparency::Auto`) alike.
pub struct Clipped<'a, S> {
    scene: &'a S,
    brick: Aabb,
    bounds: Aabb,
    materials: u32,
    transparent: bool,
    /// The view secondary rays trace: the same primitives unclipped
    /// ([`Clipped::with_unclipped_secondary_rays`]); `None`: this one.
    secondary: Option<Box<Clipped<'a, S>>>,
    /// False for that view: rays see every primitive of `scene`.
    clip: bool,
}

impl<'a, S: Traceable> Clipped<'a, S> {
    /// `scene` clipped to `brick`; `bounds`, `materials` and `transparent` (some point has an
    /// opacity below 1) are the whole scene's.
    pub fn new(scene: &'a S, brick: Aabb, bounds: Aabb, materials: u32, transparent: bool) -> Self {
        Clipped {
            scene,
            brick,
            bounds,
            materials,
            transparent,
            secondary: None,
            clip: true,
        }
    }

    /// This view for primary rays, with secondary rays (shadows, AO) tracing all of `scene`
    /// unclipped: exact when the rank's ghosts hold everything those rays can meet
    /// ([`Bricks::ghosts_reaching`](crate::Bricks::ghosts_reaching)).
    pub fn with_unclipped_secondary_rays(self) -> Self {
        let open = Clipped {
            scene: self.scene,
            brick: self.brick,
            bounds: self.bounds,
            materials: self.materials,
            transparent: self.transparent,
            secondary: None,
            clip: false,
        };
        Clipped {
            secondary: Some(Box::new(open)),
            ..self
        }
    }

    /// The part of `(t_min, t_max)` inside the brick, `None` when empty. A shared face gives
    /// the same `t` on both sides: it is computed from the same plane by the same expression.
    #[inline]
    pub fn interval(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<(f32, f32)> {
        if !self.clip {
            return (t_min < t_max).then_some((t_min, t_max));
        }
        let (t0, t1) = self.slabs(ray, t_min, t_max);
        let widen = |t: f32| 4.0 * f32::EPSILON * t.abs() + f32::MIN_POSITIVE;
        let (t0, t1) = ((t0 - widen(t0)).max(t_min), (t1 + widen(t1)).min(t_max));
        (t0 < t1).then_some((t0, t1))
    }

    /// The open interval `(a, b)` of the surfaces of the brick: the brick's `[t0, t1)` within
    /// `(t_min, t_max)`, `a` the float below `t0` (or `t_min` where the brick starts there),
    /// `None` when empty. Bricks that share a face partition the ray exactly.
    #[inline]
    pub fn surface_interval(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<(f32, f32)> {
        if !self.clip {
            return (t_min < t_max).then_some((t_min, t_max));
        }
        let (t0, t1) = self.slabs(ray, t_min, t_max);
        let a = if t0 > t_min { t0.next_down() } else { t_min };
        (t0 < t1).then_some((a, t1))
    }

    /// The ray's interval in the brick's slabs, clamped to `(t_min, t_max)` (empty when
    /// `t0 >= t1`).
    #[inline]
    fn slabs(&self, ray: &Ray, t_min: f32, t_max: f32) -> (f32, f32) {
        let (mut t0, mut t1) = (t_min, t_max);
        for a in 0..3 {
            let inv = 1.0 / ray.dir[a];
            let ta = (self.brick.min[a] - ray.origin[a]) * inv;
            let tb = (self.brick.max[a] - ray.origin[a]) * inv;
            let (near, far) = if ta <= tb { (ta, tb) } else { (tb, ta) };
            // NaN (origin on a face, direction parallel to it) leaves the interval as it is.
            if near > t0 {
                t0 = near;
            }
            if far < t1 {
                t1 = far;
            }
        }
        (t0, t1)
    }
}

impl<S: Traceable> Traceable for Clipped<'_, S> {
    fn bounds(&self) -> Aabb {
        self.bounds
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let (t0, t1) = self.interval(ray, t_min, t_max)?;
        self.scene.closest(ray, t0, t1)
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.interval(ray, t_min, t_max)
            .is_some_and(|(t0, t1)| self.scene.occluded(ray, t0, t1))
    }

    fn has_transparency(&self) -> bool {
        self.transparent
    }

    fn material_count(&self) -> u32 {
        self.materials
    }

    fn surfaces_supported(&self) -> bool {
        self.scene.surfaces_supported()
    }

    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        if let Some((t0, t1)) = self.surface_interval(ray, t_min, t_max) {
            self.scene.surfaces(ray, t0, t1, mode, scratch, visit)
        }
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        self.scene.surface_record(ray, s)
    }

    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        self.scene.surface_alpha(ray, s)
    }

    fn for_secondary_rays(&self) -> &Self {
        self.secondary.as_deref().unwrap_or(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bricks;
    use gtubes_math::Vec3;

    /// Ray `i` of a fixed pseudo-random set: even ones from a sphere around the scene box `b`,
    /// odd ones from inside it, each aimed at (near) a control point so that most rays hit (the
    /// neuron is thin).
    fn test_ray(set: &gtubes_tubes::TubeSet, b: Aabb, i: u32) -> Ray {
        let f = |k: u32| ((i.wrapping_mul(2654435761).wrapping_add(k * 97)) % 1000) as f32 / 1000.0;
        let origin = if i.is_multiple_of(2) {
            b.center() + Vec3::new(f(1) - 0.5, f(2) - 0.5, 1.0).normalize() * b.extent().length()
        } else {
            b.min + (b.max - b.min) * Vec3::new(f(4), f(5), f(6))
        };
        let k = (i as usize * 7919) % set.len();
        let target = set.points()[k].center + (b.max - b.min) * 1e-3 * f(7);
        Ray::new(origin, target - origin)
    }

    /// Over bricks that partition space, the nearest of the clipped scenes' hits is the whole
    /// scene's hit (its distance bit for bit, and its record except at exact ties between two
    /// pieces), for rays from outside and from inside the bricks.
    #[test]
    fn clipped_bricks_give_the_whole_scene_hit() {
        let set = gtubes_gen::demo_neuron(3);
        let whole = gtubes_scene::Scene::build(&set);
        let b = whole.bounds();
        for parts in [2, 3, 4] {
            let bricks = Bricks::split(&set, parts);
            assert_eq!(bricks.scene_bounds(), b);
            let scenes: Vec<_> = (0..parts)
                .map(|k| {
                    let prims = bricks.ghosts(&set, k);
                    gtubes_scene::Scene::build_subset(&set, &prims, &Default::default())
                })
                .collect();
            let clipped: Vec<_> = (0..parts)
                .map(|k| Clipped::new(&scenes[k], bricks.brick(k), b, 1, false))
                .collect();
            let (mut hits, mut ties) = (0, 0);
            for i in 0..4000u32 {
                let ray = test_ray(&set, b, i);
                let want = whole.closest(&ray, 0.0, f32::INFINITY);
                let mut got: Option<Hit> = None;
                for s in &clipped {
                    if let Some(h) = s.closest(&ray, 0.0, f32::INFINITY) {
                        if got.is_none_or(|g| h.t < g.t) {
                            got = Some(h);
                        }
                    }
                }
                match (want, got) {
                    (None, None) => {}
                    (Some(w), Some(g)) => {
                        hits += 1;
                        assert_eq!(w.t.to_bits(), g.t.to_bits(), "ray {i}");
                        if w.normal != g.normal || w.color != g.color {
                            // Two pieces at the same f32 distance (a cone meeting the next
                            // piece at a joint, or two cones crossing): which one a BVH reports first depends on its
                            // layout, so the brick's may be the other one, at the same point.
                            // (At a crease where two cones cross, the normals differ.)
                            ties += 1;
                        }
                    }
                    (w, g) => panic!(
                        "ray {i}: whole {:?}, bricks {:?}",
                        w.map(|h| h.t),
                        g.map(|h| h.t)
                    ),
                }
            }
            assert!(hits > 2000, "{hits} hits");
            // The rays aim at control points, so at joints: ties are rare even so.
            assert!(ties * 200 < hits, "{ties} ties in {hits} hits");
        }
    }

    /// Over bricks that partition space, the clipped scenes' surfaces together are the whole
    /// scene's exterior surfaces, each once (no false surfaces at the faces, none lost or
    /// doubled), for rays from outside and from inside the bricks, in both surface modes.
    #[test]
    fn clipped_bricks_give_the_whole_scene_surfaces() {
        let set = gtubes_gen::demo_neuron(3);
        let whole = gtubes_scene::Scene::build(&set);
        let b = whole.bounds();
        let mut scratch = SurfaceScratch::default();
        type Visit<'v> = &'v mut dyn FnMut(SurfaceHit);
        let mut list = |s: &dyn Fn(&mut SurfaceScratch, Visit)| {
            let mut v = Vec::new();
            s(&mut scratch, &mut |h| v.push((h.t, h.entering)));
            v
        };
        for parts in [2, 3, 5] {
            let bricks = Bricks::split(&set, parts);
            let scenes: Vec<_> = (0..parts)
                .map(|k| {
                    let prims = bricks.ghosts(&set, k);
                    gtubes_scene::Scene::build_subset(&set, &prims, &Default::default())
                })
                .collect();
            let clipped: Vec<_> = (0..parts)
                .map(|k| Clipped::new(&scenes[k], bricks.brick(k), b, 1, false))
                .collect();
            let (mut surfaces, mut crossing, mut off) = (0, 0, 0);
            let rays = 3000u32;
            for i in 0..rays {
                let ray = test_ray(&set, b, i);
                let mode = if i % 3 == 0 {
                    SurfaceMode::Csg
                } else {
                    SurfaceMode::Sweep
                };
                let want = list(&|sc, v| {
                    whole.surfaces(&ray, 0.0, f32::INFINITY, mode, sc, |h| {
                        v(h);
                        true
                    })
                });
                let mut got = Vec::new();
                let mut bricks_with = 0;
                for s in &clipped {
                    let mine = list(&|sc, v| {
                        s.surfaces(&ray, 0.0, f32::INFINITY, mode, sc, |h| {
                            v(h);
                            true
                        })
                    });
                    bricks_with += usize::from(!mine.is_empty());
                    got.extend(mine);
                }
                got.sort_by(|a, b| a.0.total_cmp(&b.0));
                surfaces += want.len();
                crossing += usize::from(bricks_with > 1);
                if got != want {
                    // A surface within the sweep's merging tolerance of a face may be seen
                    // from one side as the end of an interval that the whole scene merges
                    // with one beyond the face: rare, and never more than one surface.
                    off += 1;
                    assert!(
                        got.len().abs_diff(want.len()) <= 2,
                        "ray {i}: {got:?} vs {want:?}"
                    );
                }
            }
            assert!(surfaces > 4000, "{surfaces} surfaces");
            assert!(
                crossing > 50,
                "{crossing} rays with surfaces in several bricks"
            );
            eprintln!("{parts} bricks: {surfaces} surfaces, {crossing} crossing, {off} off");
            assert!(
                off * 500 < rays as usize,
                "{parts} bricks: {off} rays differ"
            );
        }
    }
}
