/// A ray `origin + t * dir`. `dir` is unit length everywhere in gtubes, so `t` is a distance
/// (the depth AOV and the peer programs rely on this).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: crate::Vec3,
    /// Unit direction.
    pub dir: crate::Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir` (normalised here).
    pub fn new(origin: crate::Vec3, dir: crate::Vec3) -> Self {
        Ray {
            origin,
            dir: dir.normalize(),
        }
    }

    /// The point at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> crate::Vec3 {
        self.origin + self.dir * t
    }
}
