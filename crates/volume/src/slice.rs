//! Slices: planes through the volume, bounded by its box, coloured by its values.
//!
//! A [`Slice`] is the world plane `n · x = offset` of a [`SlicePlane`]: an index plane (voxel
//! axis `i`, `j` or `k` at an index, or at a fraction of the way from the first voxel centre to
//! the last), a world plane (`x`, `y` or `z` in mm, RAS+) or an oblique plane through a point.
//! The renderers see it as a surface: a ray crosses it once, where the crossing lies inside the
//! volume's box (`[−½, n − ½]³` in index space), and nowhere else. The colour there is the
//! volume's value through the transfer function's window as a grey ramp, or through the
//! transfer function's colours; the opacity is a constant (1 by default: the slice hides what
//! lies behind it) or the transfer function's opacity `α` at the value.

use gtubes_math::Vec3;

use crate::medium::Medium;
use crate::Volume;

/// Where a slice lies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SlicePlane {
    /// Voxel axis `axis` (0 = i, 1 = j, 2 = k) at a continuous index.
    Index {
        /// 0, 1 or 2.
        axis: usize,
        /// Index (voxel centres at integers).
        index: f64,
    },
    /// Voxel axis `axis` at `fraction · (n − 1)`: 0 is the first voxel centre, 1 the last.
    Fraction {
        /// 0, 1 or 2.
        axis: usize,
        /// In `[0, 1]`.
        fraction: f64,
    },
    /// World axis `axis` (0 = x, 1 = y, 2 = z, RAS+) at `mm`.
    World {
        /// 0, 1 or 2.
        axis: usize,
        /// World coordinate.
        mm: f64,
    },
    /// Through `point` with normal `normal` (world).
    Oblique {
        /// A point of the plane.
        point: [f64; 3],
        /// Its normal (any length but 0).
        normal: [f64; 3],
    },
}

/// How a slice is coloured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SliceColor {
    /// A grey ramp over the transfer function's window (black at its low end, white at its
    /// high end, perceptually even: the ramp is linear in sRGB).
    #[default]
    Window,
    /// The transfer function's colour map.
    Tf,
}

/// How opaque a slice is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SliceOpacity {
    /// A constant in `[0, 1]` (1: hides everything behind it).
    Constant(f32),
    /// The transfer function's opacity `α` at the value.
    Tf,
}

impl Default for SliceOpacity {
    fn default() -> Self {
        SliceOpacity::Constant(1.0)
    }
}

/// Why a slice cannot be placed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SliceError {
    /// The axis is not 0, 1 or 2.
    #[error("slice axis {0} is not 0, 1 or 2")]
    Axis(usize),
    /// An index or fraction past the volume.
    #[error("slice {what} is outside the volume ({range})")]
    Outside {
        /// `k = 400`.
        what: String,
        /// What is allowed.
        range: String,
    },
    /// The normal is zero or not finite, or a value is not finite.
    #[error("slice plane {0} is not usable (zero normal or a value that is not finite)")]
    Plane(String),
    /// The plane does not cross the volume's box.
    #[error("slice plane {0} does not cross the volume's box")]
    Misses(String),
    /// The opacity is not in `[0, 1]`.
    #[error("slice opacity {0} is not in [0, 1]")]
    Opacity(f32),
}

/// One slice placed in world space (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slice {
    plane: SlicePlane,
    normal: Vec3,
    offset: f32,
    /// Colour rule.
    pub color: SliceColor,
    /// Opacity rule.
    pub opacity: SliceOpacity,
}

impl Slice {
    /// Places `plane` in the world of `vol`.
    pub fn new(
        plane: SlicePlane,
        color: SliceColor,
        opacity: SliceOpacity,
        vol: &Volume,
    ) -> Result<Slice, SliceError> {
        if let SliceOpacity::Constant(a) = opacity {
            if !(0.0..=1.0).contains(&a) {
                return Err(SliceError::Opacity(a));
            }
        }
        let dims = vol.dims();
        let name = ["i", "j", "k"];
        let index_plane = |axis: usize, c: f64| -> ([f64; 3], f64) {
            // index_axis(x) = m · x + t = c.
            let r = vol.to_index().0[axis];
            let len = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            ([r[0] / len, r[1] / len, r[2] / len], (c - r[3]) / len)
        };
        let check_axis = |axis: usize| {
            if axis < 3 {
                Ok(())
            } else {
                Err(SliceError::Axis(axis))
            }
        };
        let (n, off) = match plane {
            SlicePlane::Index { axis, index } => {
                check_axis(axis)?;
                let hi = dims[axis] as f64 - 1.0;
                if !(index >= 0.0 && index <= hi) {
                    return Err(SliceError::Outside {
                        what: format!("{} = {index}", name[axis]),
                        range: format!("{} = 0..{hi}", name[axis]),
                    });
                }
                index_plane(axis, index)
            }
            SlicePlane::Fraction { axis, fraction } => {
                check_axis(axis)?;
                if !(0.0..=1.0).contains(&fraction) {
                    return Err(SliceError::Outside {
                        what: format!("{} = {fraction}", name[axis]),
                        range: "a fraction in [0, 1]".into(),
                    });
                }
                index_plane(axis, fraction * (dims[axis] as f64 - 1.0))
            }
            SlicePlane::World { axis, mm } => {
                check_axis(axis)?;
                let mut n = [0.0; 3];
                n[axis] = 1.0;
                (n, mm)
            }
            SlicePlane::Oblique { point, normal } => {
                let len =
                    (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt();
                if !(len > 0.0 && len.is_finite() && point.iter().all(|x| x.is_finite())) {
                    return Err(SliceError::Plane(format!("{plane:?}")));
                }
                let n = normal.map(|x| x / len);
                (n, n[0] * point[0] + n[1] * point[1] + n[2] * point[2])
            }
        };
        if !(off.is_finite() && n.iter().all(|x| x.is_finite())) {
            return Err(SliceError::Plane(format!("{plane:?}")));
        }
        // Does the plane cross the box? Signed distances of the eight corners.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for c in 0..8 {
            let q = [0, 1, 2].map(|a| {
                if c >> a & 1 == 1 {
                    dims[a] as f64 - 0.5
                } else {
                    -0.5
                }
            });
            let p = vol.to_world().apply(q);
            let s = n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - off;
            lo = lo.min(s);
            hi = hi.max(s);
        }
        if !(lo <= 0.0 && hi >= 0.0) {
            return Err(SliceError::Misses(format!("{plane:?}")));
        }
        Ok(Slice {
            plane,
            normal: Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32),
            offset: off as f32,
            color,
            opacity,
        })
    }

    /// Where it was asked to lie.
    pub fn plane(&self) -> SlicePlane {
        self.plane
    }

    /// Unit world normal `n` of `n · x = offset`.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// `offset` of `n · x = offset`.
    pub fn offset(&self) -> f32 {
        self.offset
    }

    /// The ray distance of the crossing with `t_min < t < t_max` inside the volume's box, if
    /// any (`d` unit).
    #[inline]
    pub fn hit(&self, m: &Medium, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        let den = self.normal.dot(d);
        if den == 0.0 {
            return None;
        }
        let t = (self.offset - self.normal.dot(o)) / den;
        if !(t > t_min && t < t_max) {
            return None;
        }
        m.inside(m.index_of(o + d * t)).then_some(t)
    }

    /// Colour (linear RGB) and opacity at world point `p` of the slice.
    pub fn shade(&self, m: &Medium, p: Vec3) -> ([f32; 3], f32) {
        let Some(v) = m.value_at(m.index_of(p)) else {
            return ([0.0; 3], 0.0);
        };
        if v.is_nan() {
            return ([0.0; 3], 0.0);
        }
        let tf = m.tf();
        let color = match self.color {
            SliceColor::Window => {
                let x = tf.x_of(v).clamp(0.0, 1.0) as f32;
                [srgb_to_linear(x); 3]
            }
            SliceColor::Tf => {
                let e = tf.at(v);
                [e[0], e[1], e[2]]
            }
        };
        let alpha = match self.opacity {
            SliceOpacity::Constant(a) => a,
            SliceOpacity::Tf => tf.alpha(v),
        };
        (color, alpha)
    }

    /// True when every point of the slice has opacity 1.
    pub fn is_opaque(&self) -> bool {
        self.opacity == SliceOpacity::Constant(1.0)
    }
}

/// The sRGB decoding of `x ∈ [0, 1]`.
fn srgb_to_linear(x: f32) -> f32 {
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Affine, MediumOptions, TransferFunction, Voxels};
    use std::sync::Arc;

    fn medium() -> Medium {
        // 10 x 20 x 30, 2 mm voxels, rotated 90° about z (i → +y, j → −x), value = k.
        let dims = [10u32, 20, 30];
        let raw: Vec<u8> = (0..6000).map(|n| (n / 200) as u8).collect();
        let a = Affine([
            [0.0, -2.0, 0.0, 5.0],
            [2.0, 0.0, 0.0, -3.0],
            [0.0, 0.0, 2.0, 1.0],
        ]);
        let v = Volume::new(dims, Voxels::U8(raw), a, 1.0, 0.0).unwrap();
        let tf = TransferFunction::new((0.0, 29.0), 1.0, |x| [x, 0.0, 0.0], |x| x).unwrap();
        Medium::new(Arc::new(v), tf, MediumOptions::default())
    }

    #[test]
    fn index_and_world_planes_lie_where_asked() {
        let m = medium();
        let v = m.volume().clone();
        let s = |p| Slice::new(p, SliceColor::Window, SliceOpacity::default(), &v);
        // k = 12 is the world plane z = 1 + 24 = 25.
        let k = s(SlicePlane::Index {
            axis: 2,
            index: 12.0,
        })
        .unwrap();
        assert!((k.normal() - Vec3::Z).length() < 1e-6 && (k.offset() - 25.0).abs() < 1e-5);
        // i = 0.5 (fraction) is index 4.5: y = −3 + 9 = 6.
        let i = s(SlicePlane::Fraction {
            axis: 0,
            fraction: 0.5,
        })
        .unwrap();
        assert!((i.normal() - Vec3::Y).length() < 1e-6 && (i.offset() - 6.0).abs() < 1e-5);
        // A ray down −z from above hits k = 12 at depth 100 − 25 when inside the box.
        let hit = k.hit(
            &m,
            Vec3::new(-10.0, 5.0, 100.0),
            -Vec3::Z,
            0.0,
            f32::INFINITY,
        );
        assert!((hit.unwrap() - 75.0).abs() < 1e-4);
        // ... and not beside the box (x beyond 5 + 1 = 6: j = −0.5 is x = 6).
        assert!(k
            .hit(&m, Vec3::new(6.5, 5.0, 100.0), -Vec3::Z, 0.0, f32::INFINITY)
            .is_none());
        // The value there is 12: grey 12/29 in sRGB.
        let (c, a) = k.shade(&m, Vec3::new(-10.0, 5.0, 25.0));
        assert!(
            (c[0] - srgb_to_linear(12.0 / 29.0)).abs() < 1e-4 && a == 1.0,
            "{c:?}"
        );
        let w = s(SlicePlane::World { axis: 2, mm: 30.0 }).unwrap();
        assert_eq!((w.normal(), w.offset()), (Vec3::Z, 30.0));
        assert!(s(SlicePlane::Index {
            axis: 2,
            index: 30.0
        })
        .is_err());
        assert!(s(SlicePlane::Fraction {
            axis: 1,
            fraction: 1.5
        })
        .is_err());
        assert!(s(SlicePlane::World { axis: 2, mm: 200.0 }).is_err());
        assert!(s(SlicePlane::Oblique {
            point: [0.0; 3],
            normal: [0.0; 3]
        })
        .is_err());
        assert!(s(SlicePlane::Index {
            axis: 3,
            index: 0.0
        })
        .is_err());
    }
}
