//! The triangle mesh a VTK or ParaView user would make of a tube set, with every vertex on the
//! exact surface.
//!
//! # The stump
//!
//! A link joins sphere a = (p0, r0) (the predecessor) and b = (p1, r1). With L = |p1 − p0|,
//! unit axis e = (p1 − p0)/L, dr = r1 − r0 and g = L² − dr², the cone tangent to both spheres
//! touches a along the circle at axial position s0 = −r0·dr/L from p0 with radius r0·√g/L, and b
//! along the circle at s1 = L − r1·dr/L with radius r1·√g/L (`docs/design.md`). Both rings are
//! cut into `n` vertices at the same angles θ_j = 2πj/n in a frame (u, v) ⊥ e, so the quads
//! between them are planar trapezoids lying on the cone: each vertex is on the exact surface.
//! The outward normal there is the sphere's normal (the cone is tangent to the sphere along the
//! ring), (−dr·e + √g·w(θ))/L with w(θ) = cos θ·u + sin θ·v, the same at both rings. Where one
//! sphere contains the other (g ≤ 0) or the points coincide the link is only the bigger sphere
//! and gets no stump.
//!
//! # Frames without twist
//!
//! If every stump picked its own frame, consecutive rings would be rotated against each other
//! and shading would show a spiral of facets. The frame of a link is instead carried over from
//! its predecessor's link by the rotation that takes the old axis onto the new one about their
//! common normal (discrete parallel transport, the rotation-minimising frame of a polyline):
//! for unit axes e, e' with c = e·e' and k = e × e', Rodrigues' formula for that rotation is
//! R·x = c·x + k × x + k (k·x)/(1 + c). Roots, and links after a reversal (c ≈ −1), take any
//! perpendicular. Branches each transport their parent's frame.
//!
//! # The spheres
//!
//! A latitude–longitude sphere about the world z axis (`quality.rs` for the counts), vertices
//! exactly at distance r from the centre up to f32 rounding. Caps and sphere insides overlap:
//! each stump and each sphere is a closed surface of its own (with caps), as a
//! sphere-glyph-plus-tube pipeline produces; the union is what is rendered.

use gtubes_math::{srgb, Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

use crate::Quality;

/// A triangle mesh with per-vertex normals and colours. Triangles wind counter-clockwise seen
/// from outside (the normal of `(v0, v1, v2)` is `(v1 − v0) × (v2 − v0)`, pointing out).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit outward normal of the exact surface at each vertex.
    pub normals: Vec<Vec3>,
    /// sRGB colour of each vertex (alpha 255): the colour of the point it belongs to.
    pub colors: Vec<[u8; 4]>,
    /// Vertex indices, three per triangle, each `< positions.len()`.
    pub triangles: Vec<[u32; 3]>,
    /// Number of stumps made (links minus degenerate ones).
    pub stumps: usize,
    /// Number of spheres made (0 without spheres; points of radius 0 get none).
    pub spheres: usize,
}

impl Mesh {
    /// Bytes held by positions and triangle indices: what a ray tracer needs to trace it.
    pub fn geometry_bytes(&self) -> usize {
        self.positions.len() * 12 + self.triangles.len() * 12
    }

    /// Bytes held by normals and colours (shading attributes).
    pub fn attribute_bytes(&self) -> usize {
        self.normals.len() * 12 + self.colors.len() * 4
    }
}

/// The colour of points without one, the peers' eye-light colour (as `gtubes-scene` uses).
pub const DEFAULT_COLOR: [f32; 3] = [0.9, 0.8, 0.6];

/// Whether link (a → b) has a stump, and its two rings: (centre, radius) at a and at b, with
/// the normal's axial and radial weights (−dr/L, √g/L).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stump {
    pub c0: Vec3,
    pub rho0: f32,
    pub c1: Vec3,
    pub rho1: f32,
    pub axis: Vec3,
    pub n_axial: f32,
    pub n_radial: f32,
}

/// The stump of the link from `a` (predecessor) to `b`, or `None` when the link is degenerate
/// (coincident centres, one sphere inside the other, or both radii zero).
pub(crate) fn stump(a: Sphere, b: Sphere) -> Option<Stump> {
    let d = b.center - a.center;
    let len = d.length();
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    let dr = b.radius - a.radius;
    // (L - dr)(L + dr) rounds better than L² - dr² when |dr| is close to L.
    let g = (len - dr) * (len + dr);
    if g <= 0.0 || (a.radius <= 0.0 && b.radius <= 0.0) {
        return None;
    }
    let axis = d / len;
    let sg = g.sqrt();
    let s0 = -a.radius * dr / len;
    let s1 = len - b.radius * dr / len;
    Some(Stump {
        c0: a.center + axis * s0,
        rho0: a.radius * sg / len,
        // From b's side: p1 + (s1 - L)·e keeps the offset small where it is formed.
        c1: b.center + axis * (s1 - len),
        rho1: b.radius * sg / len,
        axis,
        n_axial: -dr / len,
        n_radial: sg / len,
    })
}

/// Any unit vector perpendicular to unit `e`, continuous except where the choice of helper
/// axis switches.
fn any_perpendicular(e: Vec3) -> Vec3 {
    let a = e.abs();
    let helper = if a.x <= a.y && a.x <= a.z {
        Vec3::X
    } else if a.y <= a.z {
        Vec3::Y
    } else {
        Vec3::Z
    };
    e.cross(helper).normalize()
}

/// Carries frame vector `u` (⊥ `e0`) to axis `e1` by the minimal rotation taking `e0` to `e1`.
fn transport(e0: Vec3, u: Vec3, e1: Vec3) -> Vec3 {
    let c = e0.dot(e1);
    let moved = if c > -0.999 {
        let k = e0.cross(e1);
        u * c + k.cross(u) + k * (k.dot(u) / (1.0 + c))
    } else {
        u // near reversal the rotation axis is ill-defined: project instead
    };
    // Re-orthogonalise: keeps the frame exact over chains of millions of links in f32.
    let p = moved - e1 * moved.dot(e1);
    let l = p.length();
    if l > 1e-3 {
        p / l
    } else {
        any_perpendicular(e1)
    }
}

/// Frame vector u of each point's link (zero for roots and degenerate links' ancestors), in an
/// order that visits every predecessor first, whatever the input order.
fn frames(set: &TubeSet) -> Vec<Vec3> {
    let n = set.len();
    // (axis, u) per point; axis zero = not computed or no axis (root, zero-length link).
    let mut axis = vec![Vec3::ZERO; n];
    let mut u = vec![Vec3::ZERO; n];
    let mut done = vec![false; n];
    let mut stack = Vec::new();
    for start in 0..n {
        // Walk up to the first computed ancestor, then compute back down.
        let mut i = start;
        while !done[i] {
            stack.push(i);
            match set.parent()[i] {
                NO_PARENT => break,
                p => i = p as usize,
            }
        }
        while let Some(i) = stack.pop() {
            done[i] = true;
            let p = set.parent()[i];
            if p == NO_PARENT {
                continue;
            }
            let p = p as usize;
            let d = set.points()[i].center - set.points()[p].center;
            let len = d.length();
            if len.is_nan() || len <= 0.0 {
                // No axis of its own: children transport the parent's frame.
                axis[i] = axis[p];
                u[i] = u[p];
                continue;
            }
            let e = d / len;
            axis[i] = e;
            u[i] = if axis[p] == Vec3::ZERO {
                any_perpendicular(e)
            } else {
                transport(axis[p], u[p], e)
            };
        }
    }
    u
}

/// Cos and sin of 2πj/n for j in 0..n, in f64 then rounded, so rings close exactly (j = n is 0).
fn circle(n: u32) -> Vec<(f32, f32)> {
    (0..n)
        .map(|j| {
            let t = std::f64::consts::TAU * j as f64 / n as f64;
            (t.cos() as f32, t.sin() as f32)
        })
        .collect()
}

/// Per-point counts and the parts each point makes.
struct Plan<'a> {
    set: &'a TubeSet,
    q: Quality,
    u: Vec<Vec3>,
    ring: Vec<(f32, f32)>,
    /// (cos φ, sin φ) of the sphere's inner latitudes k = 1..stacks.
    lat: Vec<(f32, f32)>,
    lon: Vec<(f32, f32)>,
    colors: Vec<[u8; 4]>,
}

impl Plan<'_> {
    fn has_sphere(&self, i: usize) -> bool {
        self.q.sphere_stacks() > 0 && self.set.points()[i].radius > 0.0
    }

    fn stump_of(&self, i: usize) -> Option<Stump> {
        match self.set.parent()[i] {
            NO_PARENT => None,
            p => stump(self.set.points()[p as usize], self.set.points()[i]),
        }
    }

    fn color(&self, i: usize) -> [u8; 4] {
        if self.colors.len() == 1 {
            self.colors[0]
        } else {
            self.colors[i]
        }
    }

    /// (vertices, triangles) point `i` adds.
    fn counts(&self, i: usize) -> (usize, usize) {
        let q = self.q;
        let mut c = (0, 0);
        if self.has_sphere(i) {
            c.0 += q.vertices_per_sphere() as usize;
            c.1 += q.triangles_per_sphere() as usize;
        }
        if self.stump_of(i).is_some() {
            c.0 += q.vertices_per_link() as usize;
            c.1 += q.triangles_per_link() as usize;
        }
        c
    }

    /// Writes point `i`'s parts at `out.v`, `out.t`; `base` is the global index of `out.v`'s
    /// first free vertex.
    fn emit(&self, i: usize, out: &mut Out<'_>) {
        if self.has_sphere(i) {
            self.emit_sphere(self.set.points()[i], self.color(i), out);
        }
        if let Some(st) = self.stump_of(i) {
            let p = self.set.parent()[i] as usize;
            self.emit_stump(&st, self.u[i], self.color(p), self.color(i), out);
        }
    }

    fn emit_sphere(&self, s: Sphere, color: [u8; 4], out: &mut Out<'_>) {
        let m = self.q.sphere_slices();
        let first = out.base();
        out.vertex(s.center + Vec3::Z * s.radius, Vec3::Z, color);
        for &(cp, sp) in &self.lat {
            for &(ct, st) in &self.lon {
                let n = Vec3::new(sp * ct, sp * st, cp);
                out.vertex(s.center + n * s.radius, n, color);
            }
        }
        out.vertex(s.center - Vec3::Z * s.radius, -Vec3::Z, color);
        let ring = |k: u32, j: u32| first + 1 + k * m + (j % m);
        let south = first + 1 + self.lat.len() as u32 * m;
        for j in 0..m {
            out.triangle([first, ring(0, j), ring(0, j + 1)]);
        }
        for k in 0..self.lat.len() as u32 - 1 {
            for j in 0..m {
                let (a, b, c, d) = (
                    ring(k, j),
                    ring(k + 1, j),
                    ring(k + 1, j + 1),
                    ring(k, j + 1),
                );
                out.triangle([a, b, c]);
                out.triangle([a, c, d]);
            }
        }
        let last = self.lat.len() as u32 - 1;
        for j in 0..m {
            out.triangle([south, ring(last, j + 1), ring(last, j)]);
        }
    }

    fn emit_stump(&self, st: &Stump, u: Vec3, ca: [u8; 4], cb: [u8; 4], out: &mut Out<'_>) {
        let n = self.q.sides();
        let v = st.axis.cross(u);
        let first = out.base();
        for (c, rho, col) in [(st.c0, st.rho0, ca), (st.c1, st.rho1, cb)] {
            for &(ct, s) in &self.ring {
                let w = u * ct + v * s;
                let normal = (st.axis * st.n_axial + w * st.n_radial).normalize();
                out.vertex(c + w * rho, normal, col);
            }
        }
        let r0 = |j: u32| first + j % n;
        let r1 = |j: u32| first + n + j % n;
        for j in 0..n {
            out.triangle([r0(j), r0(j + 1), r1(j + 1)]);
            out.triangle([r0(j), r1(j + 1), r1(j)]);
        }
        if self.q.caps() {
            for j in 1..n - 1 {
                out.triangle([r0(0), r0(j + 1), r0(j)]);
                out.triangle([r1(0), r1(j), r1(j + 1)]);
            }
        }
    }
}

/// Disjoint output slices of one block of points.
struct Out<'a> {
    positions: &'a mut [Vec3],
    normals: &'a mut [Vec3],
    colors: &'a mut [[u8; 4]],
    triangles: &'a mut [[u32; 3]],
    base: u32,
    nv: usize,
    nt: usize,
}

impl Out<'_> {
    fn base(&self) -> u32 {
        self.base + self.nv as u32
    }

    fn vertex(&mut self, p: Vec3, n: Vec3, c: [u8; 4]) {
        self.positions[self.nv] = p;
        self.normals[self.nv] = n;
        self.colors[self.nv] = c;
        self.nv += 1;
    }

    fn triangle(&mut self, t: [u32; 3]) {
        self.triangles[self.nt] = t;
        self.nt += 1;
    }
}

/// Points per parallel work item: large enough that the per-block bookkeeping is noise.
const BLOCK: usize = 2048;

/// Error for meshes beyond 32-bit indices.
#[derive(Debug, thiserror::Error)]
#[error("the mesh would have {vertices} vertices, more than 32-bit indices address ({max}); use fewer --sides or --sphere-stacks")]
pub struct TooLarge {
    /// Vertices the mesh would have.
    pub vertices: u64,
    /// The limit.
    pub max: u64,
}

/// Tessellates every sphere and every non-degenerate link of `set` (in parallel; the mesh is
/// identical for any thread count: points are emitted in input order, each sphere before its
/// link's stump).
pub fn tessellate(set: &TubeSet, q: Quality) -> Result<Mesh, TooLarge> {
    let k = q.sphere_stacks();
    let lat = (1..k.max(1))
        .map(|i| {
            let t = std::f64::consts::PI * i as f64 / k as f64;
            (t.cos() as f32, t.sin() as f32)
        })
        .collect();
    let colors = if set.colors().is_empty() {
        vec![encode(DEFAULT_COLOR)]
    } else {
        set.colors().par_iter().map(|&c| encode(c)).collect()
    };
    let plan = Plan {
        set,
        q,
        u: frames(set),
        ring: circle(q.sides()),
        lat,
        lon: circle(q.sphere_slices().max(1)),
        colors,
    };
    let n = set.len();
    let blocks: Vec<(usize, usize)> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            (b * BLOCK..((b + 1) * BLOCK).min(n))
                .map(|i| plan.counts(i))
                .fold((0, 0), |s, c| (s.0 + c.0, s.1 + c.1))
        })
        .collect();
    let (nv, nt) = blocks
        .iter()
        .fold((0usize, 0usize), |s, c| (s.0 + c.0, s.1 + c.1));
    // Indices are u32 (12 B per triangle, as VTK's 32-bit id builds and every GPU use).
    let max = u32::MAX as u64;
    if nv as u64 > max {
        return Err(TooLarge {
            vertices: nv as u64,
            max,
        });
    }
    let mut mesh = Mesh {
        positions: vec![Vec3::ZERO; nv],
        normals: vec![Vec3::ZERO; nv],
        colors: vec![[0; 4]; nv],
        triangles: vec![[0; 3]; nt],
        stumps: (0..n)
            .into_par_iter()
            .filter(|&i| plan.stump_of(i).is_some())
            .count(),
        spheres: (0..n)
            .into_par_iter()
            .filter(|&i| plan.has_sphere(i))
            .count(),
    };
    // Split the outputs into one disjoint set of slices per block, then fill them in parallel.
    let mut outs = Vec::with_capacity(blocks.len());
    {
        let (mut p, mut nr, mut c, mut t) = (
            &mut mesh.positions[..],
            &mut mesh.normals[..],
            &mut mesh.colors[..],
            &mut mesh.triangles[..],
        );
        let mut base = 0u32;
        for &(bv, bt) in &blocks {
            let (p0, p1) = std::mem::take(&mut p).split_at_mut(bv);
            let (n0, n1) = std::mem::take(&mut nr).split_at_mut(bv);
            let (c0, c1) = std::mem::take(&mut c).split_at_mut(bv);
            let (t0, t1) = std::mem::take(&mut t).split_at_mut(bt);
            (p, nr, c, t) = (p1, n1, c1, t1);
            outs.push(Out {
                positions: p0,
                normals: n0,
                colors: c0,
                triangles: t0,
                base,
                nv: 0,
                nt: 0,
            });
            base += bv as u32;
        }
    }
    outs.into_par_iter().enumerate().for_each(|(b, mut out)| {
        for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
            plan.emit(i, &mut out);
        }
        debug_assert_eq!((out.nv, out.nt), blocks[b]);
    });
    Ok(mesh)
}

fn encode(c: [f32; 3]) -> [u8; 4] {
    let [r, g, b] = c.map(srgb::linear_to_srgb8);
    [r, g, b, 255]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transport_keeps_straight_frames_and_turns_with_the_axis() {
        let u = transport(Vec3::Z, Vec3::X, Vec3::Z);
        assert!((u - Vec3::X).length() < 1e-6);
        // A 90° turn about y carries x (⊥ z) to -z (⊥ x).
        let u = transport(Vec3::Z, Vec3::X, Vec3::X);
        assert!((u + Vec3::Z).length() < 1e-5, "{u}");
        let u = transport(Vec3::Z, Vec3::X, -Vec3::Z);
        assert!(u.dot(Vec3::Z).abs() < 1e-6 && (u.length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn degenerate_links_have_no_stump() {
        let s = |x: f32, r: f32| Sphere::new(Vec3::new(x, 0.0, 0.0), r);
        assert!(stump(s(0.0, 2.0), s(0.5, 1.0)).is_none()); // b inside a
        assert!(stump(s(0.0, 1.0), s(0.0, 1.0)).is_none()); // same point
        assert!(stump(s(0.0, 0.0), s(1.0, 0.0)).is_none()); // a line
        let st = stump(s(0.0, 1.0), s(4.0, 1.0)).unwrap(); // cylinder
        assert!((st.rho0 - 1.0).abs() < 1e-6 && (st.c1.x - 4.0).abs() < 1e-6);
    }
}
