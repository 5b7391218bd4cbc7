//! A procedurally grown neuron: a soma with primary neurites that random-walk, taper and
//! bifurcate. Radii at forks follow Rall's 3/2 power rule (r_parent^1.5 = sum r_child^1.5), the
//! classic idealisation of dendritic trees, so the scene exercises exactly what real morphologies
//! stress: cones of every slope, tiny radii far from the soma, zero-length-free bifurcations and a
//! large soma sphere swallowing the first samples (degenerate links).

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

use crate::Pcg32;

/// SWC type ids used for the generated neurites (soma 1, axon 2, basal 3, apical 4).
pub const NEURITE_TYPES: [i32; 4] = [1, 2, 3, 4];

/// Shape parameters of [`neuron`].
#[derive(Clone, Debug)]
pub struct NeuronParams {
    /// Soma radius.
    pub soma_radius: f32,
    /// Number of primary neurites leaving the soma.
    pub neurites: u32,
    /// Radius where a neurite leaves the soma.
    pub start_radius: f32,
    /// Length of one sample step, relative to the local radius (clamped below).
    pub step: f32,
    /// Probability per step of a bifurcation.
    pub fork_probability: f32,
    /// Neurites end below this radius.
    pub min_radius: f32,
    /// Hard cap on the number of points.
    pub max_points: usize,
}

impl Default for NeuronParams {
    fn default() -> Self {
        NeuronParams {
            soma_radius: 6.0,
            neurites: 9,
            start_radius: 1.6,
            step: 2.5,
            fork_probability: 0.045,
            min_radius: 0.18,
            max_points: 200_000,
        }
    }
}

/// The built-in demo scene: a neuron of a few thousand links with per-point colours by type.
pub fn demo_neuron(seed: u64) -> TubeSet {
    demo_neuron_typed(seed).0
}

/// [`demo_neuron`] with the SWC type of each point, for type selection and colouring.
pub fn demo_neuron_typed(seed: u64) -> (TubeSet, Vec<i32>) {
    let (set, types) = neuron(&NeuronParams::default(), seed);
    let palette = |t: i32| -> [f32; 3] {
        match t {
            1 => [0.85, 0.25, 0.2],
            2 => [0.25, 0.45, 0.9],
            3 => [0.9, 0.75, 0.35],
            _ => [0.4, 0.8, 0.45],
        }
    };
    let colors = types.iter().map(|&t| palette(t)).collect();
    (
        set.with_colors(colors).expect("one colour per point"),
        types,
    )
}

/// Grows a neuron; returns the tube set and the SWC type of each point.
pub fn neuron(p: &NeuronParams, seed: u64) -> (TubeSet, Vec<i32>) {
    let mut rng = Pcg32::new(seed);
    let mut pts = vec![Sphere::new(Vec3::ZERO, p.soma_radius)];
    let mut parent = vec![-1i64];
    let mut types = vec![1];
    // Growth front: (index of last point, direction, radius, type)
    let mut front: Vec<(usize, Vec3, f32, i32)> = Vec::new();
    for k in 0..p.neurites {
        let dir = rng.unit_vector();
        let ty = if k == 0 {
            2
        } else if k % 3 == 0 {
            4
        } else {
            3
        };
        let r = if ty == 2 {
            p.start_radius * 0.6
        } else {
            p.start_radius
        };
        // First sample inside the soma: a degenerate link, as real reconstructions have.
        pts.push(Sphere::new(dir * p.soma_radius * 0.5, r));
        parent.push(0);
        types.push(ty);
        front.push((pts.len() - 1, dir, r, ty));
    }
    while let Some((mut last, mut dir, mut r, ty)) = front.pop() {
        loop {
            if pts.len() >= p.max_points || r < p.min_radius {
                break;
            }
            if rng.f32() < p.fork_probability {
                // Rall: r^1.5 = r1^1.5 + r2^1.5 with an uneven split.
                let share = rng.range(0.3, 0.7);
                let r1 = r * share.powf(2.0 / 3.0);
                let r2 = r * (1.0 - share).powf(2.0 / 3.0);
                let side = dir.cross(rng.unit_vector()).normalize_or_zero();
                let d1 = (dir + side * 0.7).normalize();
                let d2 = (dir - side * 0.7).normalize();
                front.push((last, d2, r2, ty));
                dir = d1;
                r = r1;
            }
            dir = (dir + rng.unit_vector() * 0.25).normalize();
            let step = (p.step * r).max(1.0);
            let c = pts[last].center + dir * step;
            r *= rng.range(0.985, 0.999);
            pts.push(Sphere::new(c, r));
            parent.push(last as i64);
            types.push(ty);
            last = pts.len() - 1;
        }
    }
    (
        TubeSet::new(pts, &parent).expect("generated neuron is valid"),
        types,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_branched() {
        let a = demo_neuron(3);
        let b = demo_neuron(3);
        assert_eq!(a.points(), b.points());
        let s = a.stats();
        assert_eq!(s.roots, 1);
        assert!(s.points > 1000 && s.points < 50_000, "{}", s.points);
        assert!(s.bifurcations > 20, "{}", s.bifurcations);
        assert!(s.degenerate >= 7, "soma-internal samples: {}", s.degenerate);
        assert_ne!(demo_neuron(4).points(), a.points());
    }
}
