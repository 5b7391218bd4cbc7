use crate::Vec3;

/// A control point of a tube: its sphere. 16 bytes, the only per-point geometry gtubes stores.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(C)]
pub struct Sphere {
    /// Centre.
    pub center: Vec3,
    /// Radius, finite and `>= 0` once validated by `gtubes-tubes`.
    pub radius: f32,
}

const _: () = assert!(std::mem::size_of::<Sphere>() == 16);

impl Sphere {
    /// Sphere from centre and radius.
    pub const fn new(center: Vec3, radius: f32) -> Self {
        Sphere { center, radius }
    }
}
