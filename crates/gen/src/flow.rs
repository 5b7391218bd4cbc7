//! Streamlines and pathlines traced with classic RK4 through the analytic fields of
//! [`crate::field`] (the tornado, ABC and double-gyre scenes of the evaluation), with the radius
//! encoding speed as in Han et al. 2019's tornado figure.
//!
//! **Integration.** Classic fourth-order Runge–Kutta with a fixed step `h = dt`
//! (Hairer, Nørsett, Wanner, *Solving ODEs I*, §II.1):
//!
//! ```text
//! k1 = v(x, t)            k2 = v(x + h/2 k1, t + h/2)
//! k3 = v(x + h/2 k2, t + h/2)      k4 = v(x + h k3, t + h)
//! x' = x + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```
//!
//! Streamlines freeze the field at `t0` (every `k` at time `t0`); pathlines advance the field's
//! time with the particle. `k1` of each step is the velocity at the point just stored, so a step
//! costs four field evaluations, the stored speed included. State and arithmetic are `f64`.
//!
//! **Seeds.** Line `l` draws its seed uniformly in the field's domain from
//! `Pcg32::stream(seed, l)`: output is identical for any thread count.
//!
//! **Counts.** Each line has `steps + 1` points and `steps` links unless it stops early: a line
//! ends at its last point inside the domain (the step that leaves is dropped; periodic fields
//! never stop). A line left with fewer than 2 points is dropped entirely. So
//! `points = Σ kept line lengths <= lines × (steps + 1)`, `roots = kept lines`,
//! `links = points − roots <= lines × steps`, with equality when nothing leaves (always for ABC).
//!
//! **Attributes.** `speed`: `|v|` at the point (at its time for pathlines). `time`: the
//! particle's time `t` for pathlines, the integration parameter `k · dt` for streamlines.

use glam::DVec3;
use gtubes_math::Sphere;
use rayon::prelude::*;
use std::str::FromStr;

use crate::error::{check_points, parameter};
use crate::field::{Abc, DoubleGyre, Tornado, VelocityField};
use crate::lines::{chain_parents, compact, tubes_valid_by_construction, Generated};
use crate::{GenError, Pcg32};

/// The analytic fields of the evaluation (formulas and sources in [`crate::field`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Field {
    /// Crawfis's time-dependent tornado on `[0,1]^3`.
    Tornado,
    /// The steady, periodic ABC flow on `[0, 2π]^3` (lines continue unwrapped).
    Abc,
    /// Shadden's time-dependent double gyre on `[0,2] × [0,1]`, with a layer or time as `z`.
    DoubleGyre,
}

impl Field {
    /// Every field, in CLI order.
    pub const ALL: [Field; 3] = [Field::Tornado, Field::Abc, Field::DoubleGyre];

    /// The CLI name: `tornado`, `abc` or `double-gyre`.
    pub fn name(self) -> &'static str {
        match self {
            Field::Tornado => "tornado",
            Field::Abc => "abc",
            Field::DoubleGyre => "double-gyre",
        }
    }
}

impl FromStr for Field {
    type Err = GenError;
    fn from_str(s: &str) -> Result<Field, GenError> {
        Field::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| parameter("field", s, "must be tornado, abc or double-gyre"))
    }
}

/// How the tube radius is chosen per point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RadiusRule {
    /// The same radius everywhere (finite, >= 0).
    Constant(f32),
    /// `min + (max − min) (s − s_lo) / (s_hi − s_lo)`, where `s` is the point's speed and
    /// `[s_lo, s_hi]` the speed range over the whole output, so radii span exactly `[min, max]`
    /// (all `min` when every speed is equal). Needs `0 <= min <= max`, finite.
    BySpeed {
        /// Radius at the slowest point.
        min: f32,
        /// Radius at the fastest point.
        max: f32,
    },
}

/// Parameters of [`flow_lines`]. [`FlowParams::new`] gives defaults suited to each field.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowParams {
    /// Number of lines (seeds).
    pub lines: usize,
    /// RK4 steps per line (>= 1): links per line when it does not stop early.
    pub steps: usize,
    /// Step size, finite and non-zero (negative traces backwards).
    pub dt: f64,
    /// Start time `t0` of every line (the field's time for streamlines).
    pub t0: f64,
    /// Seed of the per-line random streams.
    pub seed: u64,
    /// Radius rule.
    pub radius: RadiusRule,
    /// Pathlines (the field moves on with the particle) instead of streamlines (frozen at `t0`).
    pub pathlines: bool,
}

impl FlowParams {
    /// Defaults for `field`: 1000 lines of 200 steps, a step of about 1/200 of the domain per
    /// step at typical speed, radii by speed at about 1/1000 to 1/250 of the domain.
    pub fn new(field: Field) -> FlowParams {
        let (dt, min, max) = match field {
            Field::Tornado => (0.02, 0.001, 0.004),
            Field::Abc => (0.02, 0.006, 0.025),
            Field::DoubleGyre => (0.05, 0.002, 0.008),
        };
        FlowParams {
            lines: 1000,
            steps: 200,
            dt,
            t0: 0.0,
            seed: 1,
            radius: RadiusRule::BySpeed { min, max },
            pathlines: false,
        }
    }

    /// Splits a link budget into lines of the current `steps`: `lines = ceil(links / steps)`,
    /// so a run where nothing stops early has at least `links` links (exactly, when `steps`
    /// divides it).
    pub fn with_links(mut self, links: usize) -> FlowParams {
        self.lines = links.div_ceil(self.steps.max(1));
        self
    }

    pub(crate) fn check(&self) -> Result<usize, GenError> {
        if self.steps == 0 {
            return Err(parameter("steps", self.steps, "must be >= 1"));
        }
        if !self.dt.is_finite() || self.dt == 0.0 {
            return Err(parameter("dt", self.dt, "must be finite and non-zero"));
        }
        if !self.t0.is_finite() {
            return Err(parameter("t0", self.t0, "must be finite"));
        }
        match self.radius {
            RadiusRule::Constant(r) if !(r.is_finite() && r >= 0.0) => {
                return Err(parameter("radius", r, "must be finite and >= 0"))
            }
            RadiusRule::BySpeed { min, max }
                if !(min.is_finite() && max.is_finite() && 0.0 <= min && min <= max) =>
            {
                return Err(parameter(
                    "radius",
                    format!("{min}..{max}"),
                    "must be finite with 0 <= min <= max",
                ))
            }
            _ => {}
        }
        let slot = self.steps as u64 + 1;
        check_points(slot.saturating_mul(self.lines as u64))
    }
}

/// Traces `params.lines` streamlines or pathlines through one of the built-in fields.
///
/// ```
/// use gtubes_gen::{flow_lines, Field, FlowParams};
/// let g = flow_lines(Field::Abc, &FlowParams { lines: 10, steps: 50, ..FlowParams::new(Field::Abc) })?;
/// assert_eq!(g.links(), 500); // ABC is periodic: no line stops early
/// assert_eq!(g.attribute("speed").unwrap().len(), g.tubes.len());
/// # Ok::<(), gtubes_gen::GenError>(())
/// ```
pub fn flow_lines(field: Field, params: &FlowParams) -> Result<Generated, GenError> {
    // One monomorphised tracer per field: no dynamic dispatch in the RK4 loop.
    match field {
        Field::Tornado => flow_lines_in(&Tornado, params),
        Field::Abc => flow_lines_in(&Abc::default(), params),
        Field::DoubleGyre => flow_lines_in(&DoubleGyre::default(), params),
    }
}

/// [`flow_lines`] for any [`VelocityField`].
pub fn flow_lines_in<F: VelocityField>(
    field: &F,
    params: &FlowParams,
) -> Result<Generated, GenError> {
    let n = params.check()?;
    let slot = params.steps + 1;
    // Allocate once, exact capacity: one slot of steps + 1 points per line.
    let mut points = vec![Sphere::default(); n];
    let mut speed = vec![0f32; n];
    let mut time = vec![0f32; n];
    let const_r = match params.radius {
        RadiusRule::Constant(r) => r,
        RadiusRule::BySpeed { min, .. } => min,
    };
    let lens: Vec<usize> = points
        .par_chunks_mut(slot)
        .zip(speed.par_chunks_mut(slot))
        .zip(time.par_chunks_mut(slot))
        .enumerate()
        .map(|(l, ((pts, sp), tm))| {
            let n = trace(field, params, l as u64, pts, sp, tm, const_r);
            if n < 2 {
                0
            } else {
                n
            }
        })
        .collect();
    compact(&mut points, slot, &lens);
    compact(&mut speed, slot, &lens);
    compact(&mut time, slot, &lens);
    if let RadiusRule::BySpeed { min, max } = params.radius {
        radius_by_speed(&mut points, &speed, min, max);
    }
    let (parent, lines) = chain_parents(&lens, points.len());
    Ok(Generated {
        tubes: tubes_valid_by_construction(points, parent, Vec::new()),
        lines,
        attributes: vec![("speed".into(), speed), ("time".into(), time)],
    })
}

/// Traces line `l` into its slot; returns the number of points written (>= 1).
pub(crate) fn trace<F: VelocityField>(
    field: &F,
    p: &FlowParams,
    l: u64,
    pts: &mut [Sphere],
    speed: &mut [f32],
    time: &mut [f32],
    radius: f32,
) -> usize {
    let (lo, hi) = field.domain();
    let mut rng = Pcg32::stream(p.seed, l);
    let u = DVec3::new(rng.f32() as f64, rng.f32() as f64, rng.f32() as f64);
    let mut x = lo + (hi - lo) * u;
    let h = p.dt;
    let span = p.steps as f64 * h;
    let field_t = |t: f64| if p.pathlines { t } else { p.t0 };
    let inside = |x: DVec3| field.periodic() || (x.cmpge(lo).all() && x.cmple(hi).all());
    let mut k1 = field.velocity(x, field_t(p.t0));
    let mut store = |i: usize, x: DVec3, v: DVec3| {
        let t = p.t0 + i as f64 * h;
        let at = field.place(x, (t - p.t0) / span, p.pathlines);
        pts[i] = Sphere::new(at.as_vec3(), radius);
        speed[i] = v.length() as f32;
        time[i] = if p.pathlines { t } else { i as f64 * h } as f32;
    };
    store(0, x, k1);
    for i in 1..=p.steps {
        let t = p.t0 + (i - 1) as f64 * h;
        let next = rk4_step(field, x, k1, field_t(t + 0.5 * h), field_t(t + h), h);
        if !inside(next) {
            return i;
        }
        x = next;
        k1 = field.velocity(x, field_t(t + h));
        store(i, x, k1);
    }
    p.steps + 1
}

/// One classic RK4 step of size `h` from `x`, with `k1 = v(x, t)` given; `t_half` and `t_end` are
/// the field times of the midpoint and end stages (both `t0` for streamlines).
pub(crate) fn rk4_step<F: VelocityField>(
    field: &F,
    x: DVec3,
    k1: DVec3,
    t_half: f64,
    t_end: f64,
    h: f64,
) -> DVec3 {
    let k2 = field.velocity(x + 0.5 * h * k1, t_half);
    let k3 = field.velocity(x + 0.5 * h * k2, t_half);
    let k4 = field.velocity(x + h * k3, t_end);
    x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
}

/// Maps each point's speed linearly from the output's speed range onto `[min, max]`.
fn radius_by_speed(points: &mut [Sphere], speed: &[f32], min: f32, max: f32) {
    let range = speed
        .par_iter()
        .fold(
            || (f32::INFINITY, f32::NEG_INFINITY),
            |(a, b), &s| (a.min(s), b.max(s)),
        )
        .reduce(
            || (f32::INFINITY, f32::NEG_INFINITY),
            |(a, b), (c, d)| (a.min(c), b.max(d)),
        );
    apply_speed_radius(points, speed, min, max, range);
}

/// The radii of `points` from their `speed` mapped linearly from the speed range `(lo, hi)`
/// (of every point of the set) onto `[min, max]`.
pub(crate) fn apply_speed_radius(
    points: &mut [Sphere],
    speed: &[f32],
    min: f32,
    max: f32,
    (lo, hi): (f32, f32),
) {
    let scale = if hi > lo {
        (max - min) / (hi - lo)
    } else {
        0.0
    };
    points.par_iter_mut().zip(speed).for_each(|(p, &s)| {
        p.radius = (min + (s - lo) * scale).clamp(min, max);
    });
}

#[cfg(test)]
#[path = "flow_tests.rs"]
mod tests;
