//! Analytic velocity fields for the flow-line generators, each derived here from its published
//! definition. All evaluate in `f64`, so that RK4's truncation error, not round-off, sets the
//! accuracy; positions are rounded to `f32` only when stored.
//!
//! **Crawfis's tornado** (R. Crawfis, `tornadoSrc.c`, The Ohio State University, c. 1995; the
//! "tornado" data set of many vis papers and of Han et al. 2019, Fig. 1). On `[0,1]^3`, at height
//! `z` and time `t` (the original's integer frame number, continued to real `t`), the vortex
//! core circles around the cube's axis and the funnel widens with height:
//!
//! ```text
//! xc = 0.5 + 0.1 sin(0.04 t + 10 z)        yc = 0.5 + 0.1 cos(0.03 t + 3 z)
//! r  = 0.1 + 0.4 z^2 + 0.1 z sin(8 z)      r2 = 0.2 + 0.1 z        (funnel and damping radii)
//! d  = |(x, y) - (xc, yc)|
//! s  = 1                if |r - d| <= r2,   else 0.8 - |r - d|     (the original's discontinuity)
//! z0 = max(0, 0.1 (0.1 - d z))                                     (updraft near the core, low down)
//! d' = sqrt(d^2 + z0^2)
//! k  = (r + r2 - d') s / (d' + 1e-11) / (1 + z)
//! v  = ( k (y - yc) + 0.1 (x - xc),  -k (x - xc) + 0.1 (y - yc),  k z0 )
//! ```
//!
//! a swirl `k` around the moving core, a weak outward drift `0.1 (x - xc, y - yc)` and an
//! updraft `k z0`. Speeds are about 0 to 1; Crawfis's own note says "highest at some funnel shape".
//!
//! **ABC flow** (Arnold 1965; Dombre et al., J. Fluid Mech. 167, 1986), steady and
//! `2π`-periodic in each axis, with `A = √3, B = √2, C = 1`:
//! `u = A sin z + C cos y,  v = B sin x + A cos z,  w = C sin y + B cos x`.
//!
//! **Double gyre** (Shadden, Lekien, Marsden, Physica D 212, 2005, eq. 14), time-dependent on
//! `[0,2] × [0,1]` with `A = 0.1, ω = 0.2π, ε = 0.25` (period `2π/ω = 10`):
//! `f(x,t) = a x² + b x, a = ε sin ωt, b = 1 − 2ε sin ωt`,
//! `u = −πA sin(πf) cos(πy),  v = πA cos(πf) sin(πy) ∂f/∂x`.
//! The field is 2D; the generator's third coordinate is a layer (`z`, constant along a
//! streamline, drawn with the seed) or, for pathlines, time (see [`VelocityField::place`]).

use glam::DVec3;
use std::f64::consts::PI;

/// A velocity field the flow-line generator can trace (implement it to trace your own).
pub trait VelocityField: Sync {
    /// Velocity at position `p` and time `t`.
    fn velocity(&self, p: DVec3, t: f64) -> DVec3;
    /// The box seeds are drawn from (uniformly); lines stop when they leave it, unless the
    /// field is periodic.
    fn domain(&self) -> (DVec3, DVec3);
    /// True when the field repeats with the domain's period, so lines never leave it.
    fn periodic(&self) -> bool {
        false
    }
    /// Where the state `p` is drawn. `progress` is `(t − t0) / (steps · dt)`, in `[0, 1]` along a
    /// full-length line. Default: at `p`.
    fn place(&self, p: DVec3, _progress: f64, _pathline: bool) -> DVec3 {
        p
    }
}

/// Crawfis's tornado on `[0,1]^3` (module notes).
#[derive(Clone, Copy, Debug, Default)]
pub struct Tornado;

impl VelocityField for Tornado {
    fn velocity(&self, p: DVec3, t: f64) -> DVec3 {
        let z = p.z;
        // Core and funnel of this height's slice.
        let xc = 0.5 + 0.1 * (0.04 * t + 10.0 * z).sin();
        let yc = 0.5 + 0.1 * (0.03 * t + 3.0 * z).cos();
        let r = 0.1 + 0.4 * z * z + 0.1 * z * (8.0 * z).sin();
        let r2 = 0.2 + 0.1 * z;
        let (dx, dy) = (p.x - xc, p.y - yc);
        let d = (dx * dx + dy * dy).sqrt();
        // Swirl strength: full inside the funnel wall band, falling off outside it.
        let off = (r - d).abs();
        let s = if off > r2 { 0.8 - off } else { 1.0 };
        let z0 = (0.1 * (0.1 - d * z)).max(0.0);
        let d = (d * d + z0 * z0).sqrt();
        let k = (r + r2 - d) * s / (d + 1e-11) / (1.0 + z);
        DVec3::new(k * dy + 0.1 * dx, -k * dx + 0.1 * dy, k * z0)
    }
    fn domain(&self) -> (DVec3, DVec3) {
        (DVec3::ZERO, DVec3::ONE)
    }
}

/// The ABC (Arnold–Beltrami–Childress) flow with `A = √3, B = √2, C = 1` on `[0, 2π]^3`.
#[derive(Clone, Copy, Debug)]
pub struct Abc {
    /// Coefficient A.
    pub a: f64,
    /// Coefficient B.
    pub b: f64,
    /// Coefficient C.
    pub c: f64,
}

impl Default for Abc {
    fn default() -> Self {
        Abc {
            a: 3f64.sqrt(),
            b: 2f64.sqrt(),
            c: 1.0,
        }
    }
}

impl VelocityField for Abc {
    fn velocity(&self, p: DVec3, _t: f64) -> DVec3 {
        let (sx, cx) = p.x.sin_cos();
        let (sy, cy) = p.y.sin_cos();
        let (sz, cz) = p.z.sin_cos();
        DVec3::new(
            self.a * sz + self.c * cy,
            self.b * sx + self.a * cz,
            self.c * sy + self.b * cx,
        )
    }
    fn domain(&self) -> (DVec3, DVec3) {
        (DVec3::ZERO, DVec3::splat(2.0 * PI))
    }
    /// Lines continue into the neighbouring periodic cells, unwrapped: wrapping would cut a
    /// tube at every face it crosses.
    fn periodic(&self) -> bool {
        true
    }
}

/// Shadden's double gyre with `A = 0.1, ω = 0.2π, ε = 0.25` on `[0,2] × [0,1]`, with a layer
/// coordinate `z ∈ [0,1]`.
#[derive(Clone, Copy, Debug)]
pub struct DoubleGyre {
    /// Amplitude A.
    pub a: f64,
    /// Angular frequency ω of the oscillation.
    pub omega: f64,
    /// Oscillation amplitude ε.
    pub epsilon: f64,
}

impl Default for DoubleGyre {
    fn default() -> Self {
        DoubleGyre {
            a: 0.1,
            omega: 0.2 * PI,
            epsilon: 0.25,
        }
    }
}

impl VelocityField for DoubleGyre {
    fn velocity(&self, p: DVec3, t: f64) -> DVec3 {
        let st = (self.omega * t).sin();
        let a = self.epsilon * st;
        let b = 1.0 - 2.0 * self.epsilon * st;
        let f = a * p.x * p.x + b * p.x;
        let dfdx = 2.0 * a * p.x + b;
        let (sf, cf) = (PI * f).sin_cos();
        let (sy, cy) = (PI * p.y).sin_cos();
        DVec3::new(-PI * self.a * sf * cy, PI * self.a * cf * sy * dfdx, 0.0)
    }
    fn domain(&self) -> (DVec3, DVec3) {
        (DVec3::ZERO, DVec3::new(2.0, 1.0, 1.0))
    }
    /// Streamlines keep their seed's layer `z` (the field has no `w`); pathlines are drawn in
    /// space-time, `z = (t − t0) / (steps · dt)`, so a full-length pathline rises from 0 to 1.
    fn place(&self, p: DVec3, progress: f64, pathline: bool) -> DVec3 {
        if pathline {
            DVec3::new(p.x, p.y, progress)
        } else {
            p
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abc_matches_its_formula_and_is_periodic() {
        let f = Abc::default();
        let p = DVec3::new(0.3, 1.1, 2.5);
        let v = f.velocity(p, 0.0);
        let (a, b, c) = (3f64.sqrt(), 2f64.sqrt(), 1.0);
        let want = DVec3::new(
            a * p.z.sin() + c * p.y.cos(),
            b * p.x.sin() + a * p.z.cos(),
            c * p.y.sin() + b * p.x.cos(),
        );
        assert!((v - want).length() < 1e-12);
        let q = p + DVec3::new(2.0 * PI, -4.0 * PI, 2.0 * PI);
        assert!((f.velocity(q, 0.0) - v).length() < 1e-12);
    }

    #[test]
    fn double_gyre_walls_are_invariant() {
        // u = 0 on x = 0 and x = 2, v = 0 on y = 0 and y = 1, at every time.
        let f = DoubleGyre::default();
        for t in [0.0, 1.3, 2.5, 7.7] {
            for s in [0.1, 0.5, 0.9] {
                assert!(f.velocity(DVec3::new(0.0, s, 0.0), t).x.abs() < 1e-12);
                assert!(f.velocity(DVec3::new(2.0, s, 0.0), t).x.abs() < 1e-12);
                assert!(f.velocity(DVec3::new(2.0 * s, 0.0, 0.0), t).y.abs() < 1e-12);
                assert!(f.velocity(DVec3::new(2.0 * s, 1.0, 0.0), t).y.abs() < 1e-12);
            }
        }
        // At t = 0 it is the steady gyre pair: clockwise on the left, counter-clockwise on the right.
        let v = f.velocity(DVec3::new(0.5, 0.9, 0.0), 0.0);
        assert!(v.x > 0.0);
        let v = f.velocity(DVec3::new(1.5, 0.9, 0.0), 0.0);
        assert!(v.x < 0.0);
    }

    #[test]
    fn tornado_swirls_around_its_core_and_is_finite() {
        let f = Tornado;
        let mut max_speed: f64 = 0.0;
        for i in 0..=20 {
            for j in 0..=20 {
                for k in 0..=20 {
                    let p = DVec3::new(i as f64, j as f64, k as f64) / 20.0;
                    let v = f.velocity(p, 0.0);
                    assert!(v.is_finite(), "{p}");
                    max_speed = max_speed.max(v.length());
                }
            }
        }
        assert!(max_speed > 0.3 && max_speed < 2.0, "{max_speed}");
        // On the core itself only the updraft remains.
        let core = DVec3::new(
            0.5 + 0.1 * (10.0f64 * 0.2).sin(),
            0.5 + 0.1 * (0.6f64).cos(),
            0.2,
        );
        let v = f.velocity(core, 0.0);
        assert!(v.x.abs() < 1e-9 && v.y.abs() < 1e-9 && v.z > 0.0, "{v}");
        // The core moves with time.
        assert_ne!(f.velocity(core, 0.0), f.velocity(core, 20.0));
    }
}
