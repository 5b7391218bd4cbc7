//! Random numbers and the sample warps the stochastic renderers share.
//!
//! # Determinism
//!
//! Every (pixel, sample index, seed) triple gets its own generator, seeded by hashing the
//! triple, so a pixel's samples never depend on which thread traced which tile or in which order:
//! the image for a given `--seed` is bit-identical for any thread count. Scivis through
//! transparent tubes shades each transparent surface from a generator of its own
//! ([`Rng::for_surface`]: the triple and the surface's distance along the ray), so a surface's
//! shadow and AO samples do not depend on how many surfaces lie in front of it.
//!
//! The generator is PCG32 (O'Neill 2014: a 64-bit LCG whose output is permuted by an xorshift
//! and a data-dependent rotation). The seed hash is the SplitMix64 finaliser applied in a chain,
//! which decorrelates neighbouring pixels and consecutive sample indices.
//!
//! # Warps (pbrt-v4 chapter A.5)
//!
//! * Cosine-weighted hemisphere: Malley's method, a uniform point on the unit disk (Shirley and
//!   Chiu's concentric map, low distortion) lifted to `z = √(1 − x² − y²)`; pdf `cos θ / π`.
//! * Uniform cone of half-angle θmax: `cos θ = 1 − u₀ (1 − cos θmax)` (the solid angle is linear
//!   in cos θ), φ = 2π u₁; pdf `1 / (2π (1 − cos θmax))`.
//! * Uniform sphere: the cone with θmax = π; pdf `1 / 4π`.

use gtubes_math::Vec3;
use std::f32::consts::{FRAC_PI_4, PI};

/// PCG32 random number generator (state and odd stream increment).
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

#[inline]
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator from a 64-bit seed and a stream selector.
    pub fn new(seed: u64, stream: u64) -> Rng {
        let mut r = Rng {
            state: 0,
            inc: (stream << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    /// The generator of sample `sample` of pixel (x, y) under `seed`.
    #[inline]
    pub fn for_pixel(x: u32, y: u32, sample: u32, seed: u64) -> Rng {
        let h = splitmix64(seed);
        let h = splitmix64(h ^ (((y as u64) << 32) | x as u64));
        let h = splitmix64(h ^ sample as u64);
        Rng::new(h, splitmix64(h ^ 0x5851_F42D_4C95_7F2D))
    }

    /// The generator of the surface at distance `t` along the primary ray of sample `sample`
    /// of pixel (x, y) under `seed`: seeded by the triple and the bits of `t`, so a surface's
    /// numbers do not depend on the surfaces in front of it (scivis through transparent tubes;
    /// a data-parallel rank sees only the surfaces in its brick, at the same `t` bit for bit).
    /// A stream apart from [`Rng::for_pixel`]'s.
    #[inline]
    pub fn for_surface(x: u32, y: u32, sample: u32, seed: u64, t: f32) -> Rng {
        let h = splitmix64(seed ^ 0xD1B5_4A32_D192_ED03);
        let h = splitmix64(h ^ (((y as u64) << 32) | x as u64));
        let h = splitmix64(h ^ ((sample as u64) << 32 | t.to_bits() as u64));
        Rng::new(h, splitmix64(h ^ 0x5851_F42D_4C95_7F2D))
    }

    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// Uniform in [0, 1): the top 24 bits, so every value is exact and below 1.
    #[inline]
    pub fn f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Two uniforms in [0, 1).
    #[inline]
    pub fn f2(&mut self) -> [f32; 2] {
        [self.f32(), self.f32()]
    }
}

/// Orthonormal frame around a unit normal (Duff et al. 2017, branch-free and continuous except
/// at the sign flip of z).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// First tangent.
    pub s: Vec3,
    /// Second tangent.
    pub t: Vec3,
    /// The normal (local z).
    pub n: Vec3,
}

impl Frame {
    /// The frame with `n` as local z; `n` must be unit length.
    #[inline]
    pub fn new(n: Vec3) -> Frame {
        let sign = 1f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            s: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            t: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            n,
        }
    }

    /// World vector to local coordinates.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    /// Local coordinates to a world vector.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

/// Shirley–Chiu concentric map of the unit square onto the unit disk.
#[inline]
pub fn concentric_disk(u: [f32; 2]) -> (f32, f32) {
    let (a, b) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let (r, phi) = if a.abs() > b.abs() {
        (a, FRAC_PI_4 * (b / a))
    } else {
        (b, 2.0 * FRAC_PI_4 - FRAC_PI_4 * (a / b))
    };
    (r * phi.cos(), r * phi.sin())
}

/// Cosine-weighted direction on the local +z hemisphere; pdf = z / π.
#[inline]
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let (x, y) = concentric_disk(u);
    Vec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt())
}

/// Uniform direction in the cone of half-angle acos(cos_max) around local +z.
#[inline]
pub fn uniform_cone(u: [f32; 2], cos_max: f32) -> Vec3 {
    let cos_t = 1.0 - u[0] * (1.0 - cos_max);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// Density of [`uniform_cone`] per unit solid angle.
#[inline]
pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (2.0 * PI * (1.0 - cos_max))
}

/// Uniform direction on the unit sphere; pdf = 1 / 4π.
#[inline]
pub fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    uniform_cone(u, -1.0)
}

/// Veach's power heuristic (β = 2) for one sample from each of two strategies.
#[inline]
pub fn power_heuristic(f: f32, g: f32) -> f32 {
    let (f2, g2) = (f * f, g * g);
    if f2.is_infinite() {
        1.0
    } else if f2 + g2 == 0.0 {
        0.0
    } else {
        f2 / (f2 + g2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generators_are_deterministic_and_distinct() {
        let a: Vec<u32> = (0..4)
            .map(|_| Rng::for_pixel(3, 4, 5, 6).next_u32())
            .collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let b = Rng::for_pixel(4, 3, 5, 6).next_u32();
        let c = Rng::for_pixel(3, 4, 6, 6).next_u32();
        let d = Rng::for_pixel(3, 4, 5, 7).next_u32();
        assert!(a[0] != b && a[0] != c && a[0] != d && b != c);
        let mut r = Rng::new(1, 2);
        let mean = (0..100_000).map(|_| r.f32() as f64).sum::<f64>() / 1e5;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }

    #[test]
    fn warps_have_the_stated_moments() {
        let mut r = Rng::new(9, 1);
        let n = 200_000;
        let (mut cz, mut cone, mut sph) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..n {
            let v = cosine_hemisphere(r.f2());
            assert!((v.length() - 1.0).abs() < 1e-5 && v.z >= 0.0);
            cz += v.z as f64; // E[cos] under cos/π is 2/3
            let c = uniform_cone(r.f2(), 0.8);
            assert!(c.z >= 0.8 - 1e-6);
            cone += c.z as f64; // uniform in cos over [0.8, 1]: mean 0.9
            sph += uniform_sphere(r.f2()).z as f64;
        }
        let n = n as f64;
        assert!((cz / n - 2.0 / 3.0).abs() < 0.004, "{}", cz / n);
        assert!((cone / n - 0.9).abs() < 0.002);
        assert!((sph / n).abs() < 0.006);
        let f = Frame::new(Vec3::new(0.0, 0.6, -0.8));
        assert!(f.s.dot(f.t).abs() < 1e-6 && f.s.dot(f.n).abs() < 1e-6);
        let v = Vec3::new(0.3, -0.2, 0.9);
        assert!((f.to_world(f.to_local(v)) - v).length() < 1e-6);
    }
}
