//! Clipping shapes, and what a set of them leaves of a ray.
//!
//! A clip **removes** a region: a [`ClipShape::Plane`] the half-space its normal points into
//! (`n·(x − p) > 0`), a [`ClipShape::Box`] or [`ClipShape::Sphere`] its inside; with
//! [`Clip::invert`] it removes the outside instead (keeps only what is in the box, or behind the
//! plane's back). Each clip applies to the members of the world its [`Targets`] name.
//!
//! Along a ray every shape's region is one interval of `t` (all three are convex), so what the
//! clips of a member leave visible is a short sorted list of intervals ([`Visible`]): the
//! complement of a union of intervals, or an intersection for the inverted ones, at most one
//! interval more than there are clips. Each end of a visible interval remembers the clip (and
//! box face) that made it, for the normal of a cap there.

use gtubes_math::{Ray, Vec3};

/// Most clips a world holds (the per-ray interval list is a fixed array).
pub const MAX_CLIPS: usize = 15;

/// The region a clip removes (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClipShape {
    /// Removes `n·(x − point) > 0`; `normal` need not be unit length, but not zero.
    Plane {
        /// A point on the plane.
        point: Vec3,
        /// Points into the removed half-space.
        normal: Vec3,
    },
    /// Removes the inside of the axis-aligned box.
    Box {
        /// Smallest corner.
        min: Vec3,
        /// Largest corner.
        max: Vec3,
    },
    /// Removes the inside of the sphere.
    Sphere {
        /// Centre.
        center: Vec3,
        /// Radius, > 0.
        radius: f32,
    },
}

/// Which members of a world a clip cuts.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum Targets {
    /// Everything: the tubes and every mesh.
    #[default]
    All,
    /// The tubes only.
    Tubes,
    /// Every mesh, not the tubes.
    Meshes,
    /// The meshes of these indices (0-based, in the order they were added).
    Mesh(Vec<usize>),
    /// The volume and its slices only (`gtubes_scene::WithVolume` around the world).
    Volume,
}

impl Targets {
    /// Whether member `m` (0 = the tubes, `k + 1` = mesh `k`) is cut.
    pub fn has(&self, m: usize) -> bool {
        match self {
            Targets::All => true,
            Targets::Tubes => m == 0,
            Targets::Meshes => m > 0,
            Targets::Mesh(ks) => m > 0 && ks.contains(&(m - 1)),
            Targets::Volume => false,
        }
    }

    /// Whether the volume and its slices are cut.
    pub fn has_volume(&self) -> bool {
        matches!(self, Targets::All | Targets::Volume)
    }
}

/// One clip: a shape, its sense, whether its cut is capped, and what it cuts.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// The region removed.
    pub shape: ClipShape,
    /// Remove the outside of the shape instead of its inside.
    pub invert: bool,
    /// Close the cut with the cross-section of the solid (the tube union, or a closed mesh)
    /// instead of leaving it open.
    pub cap: bool,
    /// The members cut.
    pub targets: Targets,
}

impl Clip {
    /// Checks the shape: finite numbers, a non-zero plane normal, a box with `min ≤ max`, a
    /// positive radius. The message names the problem.
    pub fn check(&self) -> Result<(), String> {
        let finite = |v: Vec3| v.is_finite();
        match self.shape {
            ClipShape::Plane { point, normal } => {
                if !finite(point) || !finite(normal) || normal.length_squared() == 0.0 {
                    return Err("a clip plane needs a finite point and a non-zero normal".into());
                }
            }
            ClipShape::Box { min, max } => {
                if !finite(min) || !finite(max) || min.cmpgt(max).any() {
                    return Err("a clip box needs finite corners with min <= max".into());
                }
            }
            ClipShape::Sphere { center, radius } => {
                if !(finite(center) && radius > 0.0 && radius.is_finite()) {
                    return Err("a clip sphere needs a finite centre and a radius > 0".into());
                }
            }
        }
        Ok(())
    }

    /// A plane clip moved by `d` world units along its normal (into the removed side when
    /// `d > 0`); `None` for a box or a sphere.
    pub fn moved(&self, d: f32) -> Option<Clip> {
        match self.shape {
            ClipShape::Plane { point, normal } => Some(Clip {
                shape: ClipShape::Plane {
                    point: point + normal.normalize_or_zero() * d,
                    normal,
                },
                ..self.clone()
            }),
            _ => None,
        }
    }

    /// A plane clip with its normal reversed (it removes the other half-space); `None` for a
    /// box or a sphere.
    pub fn flipped(&self) -> Option<Clip> {
        match self.shape {
            ClipShape::Plane { point, normal } => Some(Clip {
                shape: ClipShape::Plane {
                    point,
                    normal: -normal,
                },
                ..self.clone()
            }),
            _ => None,
        }
    }

    /// The shape's region along the ray, `(t_in, t_out, face_in, face_out)` (faces are box
    /// faces 0..6 as axis·2 + max side; 0 for the other shapes), or `None` when the ray misses
    /// it. Plane: the removed half-space, a half-line (±∞ at the open end).
    fn span(&self, ray: &Ray) -> Option<(f32, f32, u8, u8)> {
        match self.shape {
            ClipShape::Plane { point, normal } => {
                let s0 = normal.dot(ray.origin - point);
                let sd = normal.dot(ray.dir);
                if sd == 0.0 {
                    return (s0 > 0.0).then_some((f32::NEG_INFINITY, f32::INFINITY, 0, 0));
                }
                let t = -s0 / sd;
                Some(if sd > 0.0 {
                    (t, f32::INFINITY, 0, 0)
                } else {
                    (f32::NEG_INFINITY, t, 0, 0)
                })
            }
            ClipShape::Sphere { center, radius } => {
                let oc = ray.origin - center;
                let b = oc.dot(ray.dir);
                let dd = ray.dir.length_squared();
                // The root pair from the point nearest the centre, which keeps precision far
                // from the origin.
                let h = oc - ray.dir * (b / dd);
                let disc = (radius * radius - h.length_squared()) / dd;
                if disc <= 0.0 {
                    return None;
                }
                let mid = -b / dd;
                let w = disc.sqrt();
                Some((mid - w, mid + w, 0, 0))
            }
            ClipShape::Box { min, max } => {
                let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
                let (mut f0, mut f1) = (0u8, 0u8);
                for k in 0..3 {
                    let (o, d) = (ray.origin[k], ray.dir[k]);
                    if d == 0.0 {
                        if o < min[k] || o > max[k] {
                            return None;
                        }
                        continue;
                    }
                    let (a, b) = ((min[k] - o) / d, (max[k] - o) / d);
                    let (near, far, fn_, ff) = if a <= b {
                        (a, b, 2 * k as u8, 2 * k as u8 + 1)
                    } else {
                        (b, a, 2 * k as u8 + 1, 2 * k as u8)
                    };
                    if near > t0 {
                        (t0, f0) = (near, fn_);
                    }
                    if far < t1 {
                        (t1, f1) = (far, ff);
                    }
                }
                (t0 < t1).then_some((t0, t1, f0, f1))
            }
        }
    }

    /// Unit normal at `p` on the boundary of the removed region, pointing into it (the outward
    /// normal of what is left: a cap there faces the removed side). `face` as in `span`.
    pub fn normal_into_removed(&self, p: Vec3, face: u8) -> Vec3 {
        let n = match self.shape {
            ClipShape::Plane { normal, .. } => normal.normalize(),
            ClipShape::Sphere { center, .. } => (center - p).normalize_or_zero(),
            ClipShape::Box { .. } => {
                let mut v = Vec3::ZERO;
                // Outward normal of face `face` is ±axis; into the box is its negative.
                v[(face / 2) as usize] = if face % 2 == 1 { -1.0 } else { 1.0 };
                v
            }
        };
        if self.invert {
            -n
        } else {
            n
        }
    }
}

/// One end of a visible interval: where, and the clip that made it (`NONE` at ±∞ or at the
/// query range).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    /// Ray distance.
    pub t: f32,
    /// Index of the clip whose boundary this is, or [`End::NONE`].
    pub clip: u16,
    /// Box face (0..6), 0 for planes and spheres.
    pub face: u8,
}

impl End {
    /// No clip: an end of the query range.
    pub const NONE: u16 = u16::MAX;
    fn open(t: f32) -> End {
        End {
            t,
            clip: End::NONE,
            face: 0,
        }
    }
}

/// The visible intervals of a ray for one member, sorted, disjoint.
#[derive(Clone, Copy, Debug)]
pub struct Visible {
    n: usize,
    iv: [(End, End); MAX_CLIPS + 1],
}

impl Visible {
    /// What the clips `idx` (indices into `clips`) leave of `(t_min, t_max)`.
    pub fn of(clips: &[Clip], idx: &[u16], ray: &Ray, t_min: f32, t_max: f32) -> Visible {
        let mut v = Visible {
            n: 1,
            iv: [(End::open(t_min), End::open(t_max)); MAX_CLIPS + 1],
        };
        for &c in idx {
            let clip = &clips[c as usize];
            let span = clip.span(ray);
            let end = |t: f32, face: u8| End { t, clip: c, face };
            let mut out = [(End::open(0.0), End::open(0.0)); MAX_CLIPS + 1];
            let mut n = 0;
            for &(a, b) in &v.iv[..v.n] {
                let mut keep = |lo: End, hi: End| {
                    if lo.t < hi.t && n < out.len() {
                        out[n] = (lo, hi);
                        n += 1;
                    }
                };
                match (span, clip.invert) {
                    (None, false) => keep(a, b),
                    (None, true) => {}
                    (Some((r0, r1, f0, f1)), false) => {
                        // Remove (r0, r1): what is before it and what is after it.
                        keep(a, if r0 < b.t { end(r0, f0) } else { b });
                        keep(if r1 > a.t { end(r1, f1) } else { a }, b);
                    }
                    (Some((r0, r1, f0, f1)), true) => {
                        // Keep only [r0, r1].
                        let lo = if r0 > a.t { end(r0, f0) } else { a };
                        let hi = if r1 < b.t { end(r1, f1) } else { b };
                        keep(lo, hi);
                    }
                }
            }
            v.iv[..n].copy_from_slice(&out[..n]);
            v.n = n;
        }
        v
    }

    /// The intervals, nearest first.
    pub fn intervals(&self) -> &[(End, End)] {
        &self.iv[..self.n]
    }

    /// Whether `t` lies in a visible interval.
    #[inline]
    pub fn contains(&self, t: f32) -> bool {
        self.intervals().iter().any(|(a, b)| a.t < t && t < b.t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(shape: ClipShape, invert: bool) -> Clip {
        Clip {
            shape,
            invert,
            cap: false,
            targets: Targets::All,
        }
    }

    #[test]
    fn intervals_of_each_shape() {
        let ray = Ray::new(Vec3::new(0.0, 0.0, 10.0), -Vec3::Z);
        let plane = clip(
            ClipShape::Plane {
                point: Vec3::new(0.0, 0.0, 2.0),
                normal: Vec3::Z,
            },
            false,
        );
        assert!(Targets::All.has_volume() && Targets::Volume.has_volume());
        assert!(!Targets::Tubes.has_volume() && !Targets::Volume.has(0));
        let v = Visible::of(std::slice::from_ref(&plane), &[0], &ray, 0.0, f32::INFINITY);
        // z > 2 removed: t < 8.
        assert_eq!(v.intervals().len(), 1);
        assert_eq!(v.intervals()[0].0.t, 8.0);
        assert_eq!(v.intervals()[0].0.clip, 0);
        let sphere = clip(
            ClipShape::Sphere {
                center: Vec3::ZERO,
                radius: 1.0,
            },
            false,
        );
        let v = Visible::of(&[plane, sphere.clone()], &[0, 1], &ray, 0.0, f32::INFINITY);
        let ts: Vec<(f32, f32)> = v.intervals().iter().map(|(a, b)| (a.t, b.t)).collect();
        assert_eq!(ts, [(8.0, 9.0), (11.0, f32::INFINITY)]);
        let inv = Clip {
            invert: true,
            ..sphere
        };
        let v = Visible::of(std::slice::from_ref(&inv), &[0], &ray, 0.0, f32::INFINITY);
        let ts: Vec<(f32, f32)> = v.intervals().iter().map(|(a, b)| (a.t, b.t)).collect();
        assert_eq!(ts, [(9.0, 11.0)]);
        assert_eq!(inv.normal_into_removed(Vec3::Z, 0), Vec3::Z);
        let bx = clip(
            ClipShape::Box {
                min: Vec3::splat(-1.0),
                max: Vec3::new(1.0, 1.0, 3.0),
            },
            false,
        );
        let v = Visible::of(std::slice::from_ref(&bx), &[0], &ray, 0.0, f32::INFINITY);
        let (a, b) = v.intervals()[1];
        assert_eq!((a.t, a.face), (11.0, 4));
        assert_eq!(b.t, f32::INFINITY);
        assert_eq!(v.intervals()[0].1.face, 5);
        // The ray leaves the box through its z = -1 face: the normal into the box is +z.
        assert_eq!(
            bx.normal_into_removed(Vec3::new(0.0, 0.0, -1.0), 4),
            Vec3::Z
        );
    }
}
