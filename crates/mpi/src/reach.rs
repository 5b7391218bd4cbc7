//! Where a brick's secondary rays go: the regions its ghosts must cover so that scivis's
//! shadow and ambient-occlusion rays see, in the brick's scene, everything they would see in
//! the whole scene.

use gtubes_math::{Aabb, Vec3};
use gtubes_render::{default_lights, Camera, Light, RenderSettings, RendererKind};

/// The reach of the secondary rays of `settings` (scivis; other renderers trace none that the
/// data mode accepts) from the surfaces of a scene in `bounds` seen by `cam`: the AO distance
/// under a sky with AO samples, each directional light's cone of directions, each point or
/// sphere light's box. Resolved as the renderer resolves them (default lights, an AO distance
/// of a tenth of the diagonal).
pub fn secondary_reach(settings: &RenderSettings, cam: &Camera, bounds: Aabb) -> Vec<Reach> {
    if settings.renderer != RendererKind::Scivis {
        return Vec::new();
    }
    let lights = if settings.lights.is_empty() {
        default_lights(settings.renderer, cam)
    } else {
        settings.lights.clone()
    };
    let diag = bounds.extent().length();
    let diag = if diag.is_finite() && diag > 0.0 {
        diag
    } else {
        1.0
    };
    let ao = settings.ao_distance.unwrap_or(0.1 * diag);
    lights
        .iter()
        .filter_map(|l| match *l {
            Light::Sky(_) => (settings.ao_samples > 0).then_some(Reach::Within(ao)),
            Light::Directional { dir, cos_max, .. } => Some(Reach::Towards {
                axis: -dir,
                cos_max,
            }),
            Light::Point { position, .. } => Some(Reach::Spanning(Aabb::new(position, position))),
            Light::Sphere { center, radius, .. } => Some(Reach::Spanning(Aabb::new(
                center - Vec3::splat(radius),
                center + Vec3::splat(radius),
            ))),
        })
        .collect()
}

/// Where secondary rays leaving a brick can go (what its ghosts must cover for them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reach {
    /// Anywhere within this distance of the brick: ambient-occlusion rays of that length.
    Within(f32),
    /// Along rays leaving the brick with directions in a cone of unit `axis` and half-angle
    /// `acos(cos_max)` (1: the axis alone), to any distance: a directional light's shadow
    /// rays.
    Towards {
        /// Unit direction towards the light.
        axis: Vec3,
        /// Cosine of the cone's half-angle.
        cos_max: f32,
    },
    /// Within the box spanned by the brick and this box: shadow rays towards a point or
    /// sphere light inside it.
    Spanning(Aabb),
}

impl Reach {
    /// True when a ray of this reach from a point of `brick` may meet box `l`.
    pub(crate) fn reaches(&self, brick: &Aabb, l: &Aabb) -> bool {
        match *self {
            Reach::Within(d) => meets(l, &widen(*brick, d)),
            Reach::Spanning(b) => meets(l, &brick.union(&b)),
            Reach::Towards { axis, cos_max } => {
                // `l` meets brick + s·w (s ≥ 0, w in the cone) iff the Minkowski difference
                // l − brick meets the cone from the origin.
                let m = Aabb::new(l.min - brick.max, l.max - brick.min);
                if m.min.cmple(Vec3::ZERO).all() && Vec3::ZERO.cmple(m.max).all() {
                    return true;
                }
                if cos_max >= 1.0 {
                    ray_meets(axis, &m)
                } else {
                    sphere_meets_cone(m.center(), 0.5 * m.extent().length(), axis, cos_max)
                }
            }
        }
    }
}

impl Reach {
    /// True when [`Reach::reaches`] may hold for a box inside `b` (conservative; the cone
    /// test bounds a box by a ball, which is not monotone in the box, so the ball of `b` is
    /// doubled here: it then holds the ball of every box inside `b`).
    pub(crate) fn may_reach_inside(&self, brick: &Aabb, b: &Aabb) -> bool {
        match *self {
            Reach::Towards { axis, cos_max } if cos_max < 1.0 => {
                let m = Aabb::new(b.min - brick.max, b.max - brick.min);
                if m.min.cmple(Vec3::ZERO).all() && Vec3::ZERO.cmple(m.max).all() {
                    return true;
                }
                sphere_meets_cone(m.center(), m.extent().length(), axis, cos_max)
            }
            _ => self.reaches(brick, b),
        }
    }
}

pub(crate) fn widen(b: Aabb, by: f32) -> Aabb {
    Aabb::new(b.min - Vec3::splat(by), b.max + Vec3::splat(by))
}

pub(crate) fn meets(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// True when the ray from the origin along `dir` (t ≥ 0) meets box `m` (slab test).
fn ray_meets(dir: Vec3, m: &Aabb) -> bool {
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for a in 0..3 {
        if dir[a] == 0.0 {
            if m.min[a] > 0.0 || m.max[a] < 0.0 {
                return false;
            }
            continue;
        }
        let inv = 1.0 / dir[a];
        let (ta, tb) = (m.min[a] * inv, m.max[a] * inv);
        let (near, far) = if ta <= tb { (ta, tb) } else { (tb, ta) };
        t0 = t0.max(near);
        t1 = t1.min(far);
    }
    // A relative hair, so a box the ray grazes counts.
    t0 <= t1 * (1.0 + 1e-5) + 1e-6
}

/// True when the ball (`c`, `r`) meets the cone from the origin of unit `axis` and half-angle
/// `acos(cos_max)`: its distance from the cone is at most `r`.
fn sphere_meets_cone(c: Vec3, r: f32, axis: Vec3, cos_max: f32) -> bool {
    let len = c.length();
    if len <= r {
        return true;
    }
    let phi = (c.dot(axis) / len).clamp(-1.0, 1.0).acos();
    let theta = cos_max.clamp(-1.0, 1.0).acos();
    let off = phi - theta;
    let dist = if off <= 0.0 {
        0.0
    } else if off >= std::f32::consts::FRAC_PI_2 {
        len
    } else {
        len * off.sin()
    };
    dist <= r * (1.0 + 1e-5)
}
