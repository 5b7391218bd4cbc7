//! A dense, DTI-like fibre bundle: many roughly parallel fibres that leave one region, run
//! through a narrow waist and fan out into another, like the corpus callosum between the
//! hemispheres (or, flatter, an arcuate bundle). The transparency scenes of Han et al. 2019
//! (Fig. 11) are such bundles: thousands of overlapping thin tubes.
//!
//! **Geometry.** The core curve is a half ellipse in the x–z plane, `s ∈ [0, 1]`:
//! `c(s) = (−L/2 cos πs, 0, H sin πs)`, with unit tangent `T(s)`, in-plane normal
//! `N = (−T_z, 0, T_x)` and binormal `B = ŷ`. Fibre `f` draws a cross-section offset `(a, b)`
//! uniformly in the unit disk and sits at
//!
//! ```text
//! p_f(s) = c(s) + w(s) [ (a + j_a(s)) N(s) + (b + j_b(s)) B ],   w(s) = w_waist + (w_fan − w_waist) |2s − 1|^3
//! ```
//!
//! so fibres are bundled tightly at the waist (`s = 1/2`) and fan out towards the ends. The
//! jitter `j(s) = jitter Σ_{m=1,2} A_m sin(π k_m s + φ_m)` is a smooth per-fibre wobble
//! (`A_m ∈ [0, 1)`, `k_m ∈ {1, 2, 3}`, `φ_m` uniform), and each fibre starts and ends a little
//! early or late (`s ∈ [s0, s1]`, `s0 ∈ [0, 0.06)`, `s1 ∈ (0.94, 1]`), so the ends are ragged as in
//! tractography. Points are equally spaced in `s`.
//!
//! **FA.** Fractional anisotropy is high in the coherent core and drops towards the ends (where
//! real fibres enter grey matter and cross others) and towards the bundle's rim:
//! `fa = clamp(0.8 − 0.4 |2s − 1|^4 − 0.2 (a² + b²) + δ_f + ν, 0, 1)` with a per-fibre offset
//! `δ_f ∈ [−0.05, 0.05)` and per-point noise `ν ∈ [−0.02, 0.02)`.
//!
//! Every fibre has exactly `points_per_line` points, so `links = lines × (points_per_line − 1)`.

use gtubes_math::{Sphere, Vec3};
use rayon::prelude::*;
use std::f32::consts::PI;

use crate::error::{check_points, parameter};
use crate::lines::{chain_parents, tubes_valid_by_construction, Generated};
use crate::{GenError, Pcg32};

/// Parameters of [`dti_bundle`]; lengths in millimetre-like units.
#[derive(Clone, Debug, PartialEq)]
pub struct BundleParams {
    /// Number of fibres.
    pub lines: usize,
    /// Points per fibre (>= 2).
    pub points_per_line: usize,
    /// Seed of the per-fibre random streams.
    pub seed: u64,
    /// Tube radius, finite and >= 0.
    pub radius: f32,
    /// Distance `L` between the two end regions (> 0).
    pub length: f32,
    /// Arch height `H` of the core curve (0 gives a straight bundle).
    pub arch: f32,
    /// Bundle radius at the waist (>= 0).
    pub waist: f32,
    /// Bundle radius at the fanned ends (>= 0).
    pub fan: f32,
    /// Amplitude of the per-fibre wobble, relative to the local bundle radius (>= 0).
    pub jitter: f32,
}

impl Default for BundleParams {
    /// A corpus-callosum-like arch: 80 long, 30 high, waist 4, fanning to 18; fibres 0.1 thick.
    fn default() -> Self {
        BundleParams {
            lines: 10_000,
            points_per_line: 100,
            seed: 1,
            radius: 0.1,
            length: 80.0,
            arch: 30.0,
            waist: 4.0,
            fan: 18.0,
            jitter: 0.15,
        }
    }
}

impl BundleParams {
    pub(crate) fn check(&self) -> Result<usize, GenError> {
        if self.points_per_line < 2 {
            return Err(parameter(
                "points_per_line",
                self.points_per_line,
                "must be >= 2",
            ));
        }
        let non_neg = [
            ("radius", self.radius),
            ("waist", self.waist),
            ("fan", self.fan),
            ("jitter", self.jitter),
        ];
        for (name, v) in non_neg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(parameter(name, v, "must be finite and >= 0"));
            }
        }
        if !(self.length.is_finite() && self.length > 0.0) {
            return Err(parameter("length", self.length, "must be finite and > 0"));
        }
        if !self.arch.is_finite() {
            return Err(parameter("arch", self.arch, "must be finite"));
        }
        check_points((self.lines as u64).saturating_mul(self.points_per_line as u64))
    }
}

/// Generates the bundle (module notes) with a per-point `fa` attribute in `[0, 1]`.
///
/// ```
/// let g = gtubes_gen::dti_bundle(&gtubes_gen::BundleParams { lines: 50, points_per_line: 20, ..Default::default() })?;
/// assert_eq!(g.links(), 50 * 19);
/// assert!(g.attribute("fa").unwrap().iter().all(|f| (0.0..=1.0).contains(f)));
/// # Ok::<(), gtubes_gen::GenError>(())
/// ```
pub fn dti_bundle(p: &BundleParams) -> Result<Generated, GenError> {
    let n = p.check()?;
    let slot = p.points_per_line;
    let mut points = vec![Sphere::default(); n];
    let mut fa = vec![0f32; n];
    points
        .par_chunks_mut(slot)
        .zip(fa.par_chunks_mut(slot))
        .enumerate()
        .for_each(|(l, (pts, fa))| fibre(p, l as u64, pts, fa));
    let lens = vec![slot; p.lines];
    let (parent, lines) = chain_parents(&lens, n);
    Ok(Generated {
        tubes: tubes_valid_by_construction(points, parent, Vec::new()),
        lines,
        attributes: vec![("fa".into(), fa)],
    })
}

/// Writes fibre `l` into its slot.
pub(crate) fn fibre(p: &BundleParams, l: u64, pts: &mut [Sphere], fa: &mut [f32]) {
    let mut rng = Pcg32::stream(p.seed, l);
    // Cross-section offset, uniform in the unit disk.
    let rho = rng.f32().sqrt();
    let phi = rng.range(0.0, 2.0 * PI);
    let (a, b) = (rho * phi.cos(), rho * phi.sin());
    let s0 = rng.range(0.0, 0.06);
    let s1 = 1.0 - rng.range(0.0, 0.06);
    let mut wobble = [[0f32; 3]; 4]; // (amplitude, wavenumber, phase) for j_a twice, j_b twice
    for w in &mut wobble {
        *w = [
            rng.f32(),
            (1 + rng.below(3)) as f32,
            rng.range(0.0, 2.0 * PI),
        ];
    }
    let j = |w: &[[f32; 3]], s: f32| -> f32 {
        p.jitter
            * w.iter()
                .map(|[amp, k, ph]| amp * (PI * k * s + ph).sin())
                .sum::<f32>()
    };
    let delta = rng.range(-0.05, 0.05);
    let last = (pts.len() - 1) as f32;
    for (i, (pt, fa)) in pts.iter_mut().zip(fa.iter_mut()).enumerate() {
        let s = s0 + (s1 - s0) * i as f32 / last;
        let (sin, cos) = (PI * s).sin_cos();
        let c = Vec3::new(-0.5 * p.length * cos, 0.0, p.arch * sin);
        let t = Vec3::new(0.5 * p.length * PI * sin, 0.0, p.arch * PI * cos).normalize();
        let nrm = Vec3::new(-t.z, 0.0, t.x);
        let e = (2.0 * s - 1.0).abs();
        let w = p.waist + (p.fan - p.waist) * e * e * e;
        let at = c + w * ((a + j(&wobble[..2], s)) * nrm + (b + j(&wobble[2..], s)) * Vec3::Y);
        *pt = Sphere::new(at, p.radius);
        let noise = rng.range(-0.02, 0.02);
        *fa = (0.8 - 0.4 * e.powi(4) - 0.2 * rho * rho + delta + noise).clamp(0.0, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> BundleParams {
        BundleParams {
            lines: 300,
            points_per_line: 40,
            ..Default::default()
        }
    }

    #[test]
    fn counts_fa_and_shape() {
        let p = small();
        let g = dti_bundle(&p).unwrap();
        let s = g.tubes.stats();
        assert_eq!(s.points, 300 * 40);
        assert_eq!(s.links, 300 * 39);
        assert_eq!(s.roots, 300);
        assert_eq!(g.lines, (0..300).map(|l| l * 40).collect::<Vec<u32>>());
        let fa = g.attribute("fa").unwrap();
        assert_eq!(fa.len(), s.points);
        assert!(fa.iter().all(|f| (0.0..=1.0).contains(f)));
        // Coherent core: FA is higher at the waist than at the ends, on average.
        let mean = |k: usize| (0..300).map(|l| fa[l * 40 + k]).sum::<f32>() / 300.0;
        assert!(mean(20) > mean(0) + 0.2 && mean(20) > mean(39) + 0.2);
        // Tight at the waist, fanned at the ends: spread of y across fibres.
        let spread = |k: usize| {
            let ys: Vec<f32> = (0..300)
                .map(|l| g.tubes.points()[l * 40 + k].center.y)
                .collect();
            ys.iter().fold(0f32, |m, y| m.max(y.abs()))
        };
        assert!(spread(20) < p.waist * 1.5, "{}", spread(20));
        assert!(spread(0) > p.waist * 2.0 && spread(0) < p.fan * 1.5);
        // Ends near the two regions at x = ∓L/2.
        let x0 = (0..300)
            .map(|l| g.tubes.points()[l * 40].center.x)
            .sum::<f32>()
            / 300.0;
        assert!((x0 + p.length / 2.0).abs() < 0.15 * p.length, "{x0}");
        assert!(g.tubes.points().iter().all(|q| q.radius == p.radius));
    }

    #[test]
    fn deterministic_for_any_thread_count() {
        let p = small();
        let a = dti_bundle(&p).unwrap();
        let in_pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| dti_bundle(&p).unwrap())
        };
        for b in [in_pool(1), in_pool(2), dti_bundle(&p).unwrap()] {
            assert_eq!(a.tubes.points(), b.tubes.points());
            assert_eq!(a.attributes, b.attributes);
        }
        let c = dti_bundle(&BundleParams { seed: 9, ..p }).unwrap();
        assert_ne!(a.tubes.points(), c.tubes.points());
    }

    #[test]
    fn bad_parameters() {
        let e = |p: BundleParams| dti_bundle(&p).unwrap_err();
        assert!(matches!(
            e(BundleParams {
                points_per_line: 1,
                ..small()
            }),
            GenError::Parameter {
                name: "points_per_line",
                ..
            }
        ));
        assert!(matches!(
            e(BundleParams {
                radius: f32::NAN,
                ..small()
            }),
            GenError::Parameter { name: "radius", .. }
        ));
        assert!(matches!(
            e(BundleParams {
                lines: 1 << 30,
                points_per_line: 8,
                ..small()
            }),
            GenError::TooManyPoints { .. }
        ));
    }
}
