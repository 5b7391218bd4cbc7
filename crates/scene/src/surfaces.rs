//! The exterior surfaces of the union along a ray, front to back: what transparency composites
//! (Han et al. 2019, §4.3).
//!
//! A tube set is a union `U` of spheres and tangent stumps. Seen through, only the boundary of
//! `U` is a surface: a joint sphere inside two stumps, the cap region of a bifurcation, a tube
//! crossing another, are all interior and must not show. Along a ray each piece is one solid
//! interval (both pieces are convex), so `U` meets the ray in the union of those intervals and
//! its exterior surfaces are exactly the ends of the merged intervals: entries where coverage
//! goes 0 → 1, exits where it goes 1 → 0. No piece needs to know its neighbours.
//!
//! # Two ways to find them
//!
//! * [`SurfaceMode::Csg`] is the paper's method, kept as the reference: collect the interval of
//!   every piece whose box the ray crosses, sort, sweep. Correct, but every piece along the
//!   whole ray is intersected before the first surface can be shaded.
//! * [`SurfaceMode::Sweep`] (the default) gives the same surfaces window by window, and stops
//!   as soon as the caller has seen enough (the accumulated opacity saturates). The surfaces of
//!   a window `(a, b)` are final once every piece overlapping `(a − m, b + m)` is known (`m` a
//!   few merge tolerances): every merge decision there is made by the running maximum of the
//!   exits of pieces that overlap it. So each window's pieces come from the closest-hit
//!   traversal (front to back by box, a stack), which is cut once the pieces seen hold a budget
//!   of surfaces (what the last ray its caller stopped used, on the same scratch; doubled for
//!   each further window); boxes beyond the cut are culled, and one sweep hands out the window's
//!   surfaces (the pieces are kept in order of entry as they arrive, [`insert_sorted`], so
//!   neither the budget checks nor the sweep sort). An opaque scene costs about one closest-hit query per window.
//!   ([`surfaces_windowed`]; a heap-ordered traversal that finalised surfaces against the next
//!   leaf's box entry was the method before, and lost: see `docs/benchmarks.md`.)
//!
//! A shadow or AO ray needs only the product of `1 − α` over its segment's surfaces, in any
//! order: [`Scene::transmittance`] ([`transmittance_collected`]) cuts its window where the
//! pieces seen so far would take the product below the floor.
//!
//! The windows pay only where a ray stops early; a ray that runs to its end (a transparent
//! scene the ray leaves before the opacity saturates, most shadow and AO rays) needs every
//! piece anyway, and the CSG's unordered collection with one sort gets them cheapest. So both
//! the sweep and the transmittance first ask whether the last ray on the same scratch stopped
//! early (neighbouring rays are alike): if it did not, they collect everything and sweep once,
//! stopping the visit where the caller or the floor says; if it did, they take the windows.
//! Each ray costs at most the dearer of the two, mostly the cheaper, and gets the same
//! surfaces.
//!
//! Both sweep the same intervals in the same order of entry, so they give the same surfaces
//! (only ties between intervals with equal entry may pick a different owner for it).
//!
//! # Rounding
//!
//! Where two pieces meet at a joint, the sphere's and the stump's intervals end and begin at the
//! same point (the stump's cap is the sphere's cross-section there) and rounding may open a gap
//! of a few ulps between them, which would be two false surfaces. Intervals closer than
//! `tol = 2⁻¹⁹ (‖o‖∞ + |t|) + 2⁻¹⁷ r` (`r` the piece's radius, the scale its roots are exact
//! to) are merged; a real gap that thin is invisible anyway. The slab test's box entries can be
//! off by far less, and the windows of the default sweep overlap by eight tolerances.
//!
//! A ray that only touches a piece (a zero-length interval: a tangent ray, the tip of a cone
//! ending in radius 0) crosses no surface there, as for the closest-hit kernels.
//!
//! A ray that starts inside `U` (`t_min` inside an interval) reports no entry there: its first
//! surface is the exit. Intervals are not clipped to `t_max`; an exit beyond it is not reported.

use gtubes_geom::{link_intervals4, Surface};
use gtubes_math::{Ray, Sphere};
use std::cmp::Ordering;

use crate::Scene;

/// How [`Scene::surfaces`] finds the union's surfaces (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SurfaceMode {
    /// Ordered traversal with incremental sweep and early termination.
    #[default]
    Sweep,
    /// The paper's reference: collect every interval, sort, sweep.
    Csg,
}

/// One exterior surface of the union crossed by the ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Ray distance.
    pub t: f32,
    /// Primitive slot whose piece owns the surface there.
    pub slot: u32,
    /// Which piece of the primitive.
    pub surface: Surface,
    /// True where the ray enters the union, false where it leaves.
    pub entering: bool,
}

/// Reusable buffers for [`Scene::surfaces`] (and any [`crate::Traceable::surfaces`]); keep one
/// per thread.
#[derive(Debug, Default)]
pub struct SurfaceScratch {
    all: Vec<Pending>,
    collected: Vec<SurfaceHit>,
    /// Surfaces the last windowed sweep that its caller stopped had handed out
    /// (`surfaces_windowed`): the next ray's first window is sized by it, neighbouring rays
    /// being alike (0: none stopped yet).
    stopped_at: u32,
    /// Whether the last sweep or transmittance query on this scratch stopped early (its
    /// caller had seen enough, or the product fell below the floor). When it did not, the next
    /// one collects every piece in any order and sweeps once, as the CSG does, which is the
    /// cheapest way to the end of a ray; when it did, the next one takes the windows, which
    /// pay for the pieces in front of the stop only. Neighbouring rays being alike, each ray
    /// mostly gets the cheaper of the two; either gives the same surfaces.
    stopped_last: bool,
}

impl SurfaceScratch {
    /// A scratch whose first sweep or transmittance query takes the windows, as after a ray
    /// that stopped early (a fresh one collects everything first: [`Scene::surfaces`]); later
    /// ones choose as usual. The two give the same surfaces; tests use this to check so.
    pub fn windows_first() -> Self {
        SurfaceScratch {
            stopped_last: true,
            ..Self::default()
        }
    }

    /// A buffer for scenes that collect their surfaces before visiting them (the triangle
    /// mesh sorts every crossing; a composite scene buffers its members'). The tube scene
    /// never touches it.
    pub fn collected(&mut self) -> &mut Vec<SurfaceHit> {
        &mut self.collected
    }
}

/// A piece's solid interval; the sweep takes them by increasing entry.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pending {
    t_in: f32,
    t_out: f32,
    /// `slot << 1 | 1` for the stump, `slot << 1` for the sphere.
    id: u32,
    /// Radius part of the merge tolerance.
    tol: f32,
}

impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Pending {
    /// Reversed: "greater" means "earlier" (the sweeps sort descending by it); the id breaks
    /// ties so both modes agree.
    fn cmp(&self, o: &Self) -> Ordering {
        o.t_in.total_cmp(&self.t_in).then(o.id.cmp(&self.id))
    }
}

/// 2⁻¹⁹ and 2⁻¹⁷: see "Rounding".
const TOL_T: f32 = 1.0 / 524_288.0;
const TOL_R: f32 = 1.0 / 131_072.0;

/// The merge sweep shared by both modes.
struct Sweep<F> {
    t_min: f32,
    t_max: f32,
    ray_scale: f32,
    /// Current merged interval: its end, the piece that ends it, its tolerance.
    open: Option<(f32, u32, f32)>,
    visit: F,
    stopped: bool,
}

impl<F: FnMut(SurfaceHit) -> bool> Sweep<F> {
    #[inline]
    fn tol(&self, t: f32, r_tol: f32) -> f32 {
        (self.ray_scale + t.abs()) * TOL_T + r_tol
    }

    #[inline]
    fn emit(&mut self, t: f32, id: u32, entering: bool) {
        let surface = if id & 1 == 1 {
            Surface::Cone
        } else {
            Surface::Sphere
        };
        let h = SurfaceHit {
            t,
            slot: id >> 1,
            surface,
            entering,
        };
        if !(self.visit)(h) {
            self.stopped = true;
        }
    }

    /// Takes the next interval in order of entry.
    #[inline]
    fn take(&mut self, p: Pending) {
        if let Some((end, id, tol)) = self.open {
            if p.t_in <= end + self.tol(end, tol.max(p.tol)) {
                if p.t_out > end {
                    self.open = Some((p.t_out, p.id, p.tol));
                }
                return;
            }
            self.close(end, id);
            if self.stopped {
                return;
            }
        }
        if p.t_in > self.t_min {
            self.emit(p.t_in, p.id, true);
        }
        self.open = Some((p.t_out, p.id, p.tol));
    }

    fn close(&mut self, end: f32, id: u32) {
        self.open = None;
        if end < self.t_max {
            self.emit(end, id, false);
        }
    }
}

impl Scene {
    /// Calls `visit` with each exterior surface of the union on the ray with
    /// `t_min < t < t_max`, nearest first, until it returns `false` (module docs). `ray.dir`
    /// must be unit length.
    pub fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        if mode == SurfaceMode::Csg {
            // The paper's collect-sort-sweep over every piece the ray meets.
            return sweep_collected(
                ray,
                t_min,
                t_max,
                scratch,
                |all| {
                    self.bvh.any(ray, t_min, t_max, |first, count, _| {
                        self.pieces(ray, t_min, t_max, first, count, |p| all.push(p));
                        false
                    });
                },
                visit,
            );
        }
        if !scratch.stopped_last {
            // The last ray ran to its end: collect everything, sweep once ([`stopped_last`]).
            let (mut visited, mut stopped) = (0u32, false);
            let mut visit = visit;
            sweep_collected(
                ray,
                t_min,
                t_max,
                scratch,
                |all| self.all_pieces(ray, t_min, t_max, all),
                |s| {
                    visited += 1;
                    let more = visit(s);
                    stopped = !more;
                    more
                },
            );
            if stopped {
                scratch.stopped_last = true;
                scratch.stopped_at = visited;
            }
            return;
        }
        surfaces_windowed(self, ray, t_min, t_max, scratch, visit)
    }

    /// The solid intervals of primitives `first..first + count` that overlap `t_min..t_max`,
    /// in slot order, sphere before stump. Four links at a time through the SIMD kernel
    /// `link_intervals4` (lanes gathered as for the closest-hit test, `leaf.rs`), which gives
    /// the scalar `sphere_interval` / `TangentCone::interval` results bit for bit.
    #[inline(always)]
    fn pieces<G: FnMut(Pending)>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        first: u32,
        count: u32,
        mut out: G,
    ) {
        let mut pad = [Sphere::default(); 4];
        for k in (0..count).step_by(4) {
            let g = first + k;
            let n = (count - k).min(4);
            let (a, b, has_b, valid) = crate::leaf::gather(self, g, n, &mut pad);
            lane_pieces(ray, t_min, t_max, g, a, &b, has_b, valid, &mut out);
        }
    }

    /// The transmittance of `t_min < t < t_max` through the union's exterior surfaces, each of
    /// opacity `surface_alpha · opacity`, as compositing them front to back gives it, and 0 once
    /// below `floor`: without an ordered traversal ([`transmittance_collected`]).
    pub fn transmittance(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        opacity: f32,
        floor: f32,
        scratch: &mut SurfaceScratch,
    ) -> f32 {
        transmittance_collected(self, ray, t_min, t_max, floor, scratch, |s| {
            self.surface_alpha(ray, s) * opacity
        })
    }

    /// The opacity at a surface from [`Scene::surfaces`] (1 for a set without opacities):
    /// the part of [`Scene::surface_record`] a shadow ray needs.
    #[inline]
    pub fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        if self.alpha.is_empty() {
            return 1.0;
        }
        let a = self.spheres[s.slot as usize];
        let b = self.parent_of(s.slot);
        let u = gtubes_geom::link_u(a, b, ray.at(s.t));
        self.alpha_at(s.slot, u)
    }

    /// The shading record of a surface from [`Scene::surfaces`]: the same as a closest hit at
    /// that point (the normal points out of the union, so along the ray at an exit).
    pub fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> crate::Hit {
        self.hit_record(ray, s.slot, s.t, s.surface)
    }
}

/// The solid intervals of the four gathered lanes `a`/`b` (slots `g..g + 4`, masks as the
/// wide kernels take them) that overlap `t_min..t_max`, in lane order, sphere before stump:
/// what [`Scene::surfaces`] sweeps, shared with the compact layout, whose lanes are decoded.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn lane_pieces<G: FnMut(Pending)>(
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    g: u32,
    a: &[Sphere; 4],
    b: &[Sphere; 4],
    has_b: u32,
    valid: u32,
    out: &mut G,
) {
    let r = link_intervals4(ray.origin, ray.dir, a, b, has_b, valid);
    let mut any = r.sphere_ok | r.stump_ok;
    while any != 0 {
        let i = any.trailing_zeros() as usize;
        any &= any - 1;
        let slot = g + i as u32;
        let ar = a[i].radius;
        if r.sphere_ok >> i & 1 != 0 {
            let (t_in, t_out) = (r.sphere_in[i], r.sphere_out[i]);
            if t_out > t_min && t_in < t_max && t_out > t_in {
                out(Pending {
                    t_in,
                    t_out,
                    id: slot << 1,
                    tol: ar * TOL_R,
                });
            }
        }
        if r.stump_ok >> i & 1 != 0 {
            let (t_in, t_out) = (r.stump_in[i], r.stump_out[i]);
            if t_out > t_min && t_in < t_max && t_out > t_in {
                out(Pending {
                    t_in,
                    t_out,
                    id: slot << 1 | 1,
                    tol: ar.max(b[i].radius) * TOL_R,
                });
            }
        }
    }
}

/// The paper's collect-sort-sweep ([`SurfaceMode::Csg`]) over the pieces `collect` pushes
/// into `scratch`'s buffer: [`Scene::surfaces`] in [`SurfaceMode::Csg`], and the surfaces of
/// a scene that has no ordered traversal (the compact layout) in either mode.
pub(crate) fn sweep_collected<F: FnMut(SurfaceHit) -> bool>(
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut SurfaceScratch,
    collect: impl FnOnce(&mut Vec<Pending>),
    visit: F,
) {
    let mut sw = Sweep {
        t_min,
        t_max,
        ray_scale: ray.origin.abs().max_element(),
        open: None,
        visit,
        stopped: false,
    };
    let all = &mut scratch.all;
    all.clear();
    collect(all);
    all.sort_unstable_by(|a, b| b.cmp(a));
    for &p in all.iter() {
        sw.take(p);
        if sw.stopped {
            return;
        }
    }
    if let Some((end, id, _)) = sw.open {
        sw.close(end, id);
    }
}

impl PieceSource for Scene {
    #[inline]
    fn front_to_back<F: FnMut(u32, u32, &mut f32)>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        leaf: F,
    ) {
        self.bvh.closest(ray, t_min, t_max, leaf)
    }

    #[inline]
    fn leaf_pieces(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        first: u32,
        count: u32,
        out: &mut Vec<Pending>,
    ) {
        self.pieces(ray, t_min, t_max, first, count, |p| out.push(p));
    }

    #[inline]
    fn radius_bound(&self) -> f32 {
        let b = self.bounds();
        (b.max - b.min).max_element().max(0.0)
    }

    /// The CSG's collection: the any-hit walk, which does not order the children.
    #[inline]
    fn all_pieces(&self, ray: &Ray, t_min: f32, t_max: f32, out: &mut Vec<Pending>) {
        self.bvh.any(ray, t_min, t_max, |first, count, _| {
            self.pieces(ray, t_min, t_max, first, count, |p| out.push(p));
            false
        });
    }
}

/// What the any-order transmittance ([`transmittance_collected`]) needs of a scene: a
/// closest-hit-order traversal whose culling bound the leaf may lower, and the pieces of a
/// leaf. The tube scene and the compact layout implement it over their own trees.
pub(crate) trait PieceSource {
    /// Front-to-back traversal of `t_min..t_max` as [`gtubes_bvh::Bvh::closest`]:
    /// `leaf(first, count, &mut cut)` may lower `cut` to cull every box entered beyond it.
    fn front_to_back<F: FnMut(u32, u32, &mut f32)>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        leaf: F,
    );

    /// Pushes the solid intervals of slots `first..first + count` that overlap
    /// `t_min..t_max` (as [`lane_pieces`] gives them) onto `out`.
    fn leaf_pieces(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        first: u32,
        count: u32,
        out: &mut Vec<Pending>,
    );

    /// The largest radius any piece can have (a bound: the merge tolerance's radius part).
    fn radius_bound(&self) -> f32;

    /// Pushes every piece overlapping `t_min..t_max` onto `out`, in any order (the default
    /// walks [`PieceSource::front_to_back`] without cutting it; a scene with a cheaper
    /// unordered walk overrides it).
    #[inline]
    fn all_pieces(&self, ray: &Ray, t_min: f32, t_max: f32, out: &mut Vec<Pending>) {
        self.front_to_back(ray, t_min, t_max, |first, count, _| {
            self.leaf_pieces(ray, t_min, t_max, first, count, out)
        });
    }
}

/// The transmittance of `t_min < t < t_max`: the product of `1 − alpha(s)` over the exterior
/// surfaces of the union there, exactly as compositing them front to back gives it, and 0 once it is
/// below `floor` (`floor` 0: the whole product).
///
/// # No ordered traversal
///
/// A shadow or AO ray needs only the product, and the surfaces of `(a, b)` are known exactly
/// once every piece overlapping a slightly larger window is: the running maximum of the exits
/// that decides every merge (`Sweep::take`) then sees every piece that can matter. So the
/// pieces are collected in the closest-hit traversal's order (front to back by box, a stack,
/// no heap), and as soon as those collected so far would take the product below `floor` at a
/// surface `t_s`, the traversal's bound is lowered to `t_s + m` (`m` a few merge tolerances
/// plus the slab test's rounding): boxes beyond are culled, so the ray pays for the pieces in
/// front of the cut only (the pieces kept in order as they arrive, [`insert_sorted`]). Then one
/// sweep over what was collected gives the
/// surfaces before `cut − m`, exact. Pieces found after the cut was set can only merge
/// surfaces away (two crossing tubes) and so raise the product: then the sweep ends above the
/// floor at `cut − m` and a next window starts there, its pieces collected from `m` before it
/// (a piece ending before that cannot change a surface after it) and its surfaces counted from
/// it. A segment with no piece at all costs one traversal and no sweep.
#[allow(clippy::too_many_arguments)]
pub(crate) fn transmittance_collected<S: PieceSource>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    floor: f32,
    scratch: &mut SurfaceScratch,
    mut alpha: impl FnMut(SurfaceHit) -> f32,
) -> f32 {
    let ray_scale = ray.origin.abs().max_element();
    let r_tol = scene.radius_bound() * TOL_R;
    // Margin: eight merge tolerances at `t` (the slab test's rounding is far below one).
    let margin = |t: f32| 8.0 * ((ray_scale + t.abs()) * TOL_T + r_tol);
    if !scratch.stopped_last {
        // The last query ran to its end: collect everything, sweep once (`stopped_last`).
        let all = &mut scratch.all;
        all.clear();
        scene.all_pieces(ray, t_min, t_max, all);
        if all.is_empty() {
            return 1.0;
        }
        all.sort_unstable_by(|a, b| b.cmp(a));
        let mut tr = 1.0f32;
        sweep_sorted(ray_scale, t_min, t_max, all, |s| {
            tr *= 1.0 - alpha(s);
            tr >= floor
        });
        if tr < floor {
            scratch.stopped_last = true;
            return 0.0;
        }
        return tr;
    }
    let all = &mut scratch.all;
    let mut tr = 1.0f32;
    // Surfaces are counted from `lo`; pieces are collected from `start` (`lo − m` after the
    // first window).
    let (mut lo, mut start) = (t_min, t_min);
    loop {
        all.clear();
        let mut cut = t_max;
        let mut next_check = 2usize;
        let tr_in = tr;
        scene.front_to_back(ray, start, t_max, |first, count, bound| {
            let seen = all.len();
            scene.leaf_pieces(ray, start, *bound, first, count, all);
            insert_sorted(all, seen);
            if all.len() < next_check {
                return;
            }
            next_check = all.len() + (all.len() / 2).max(2);
            // Where would the pieces seen so far take the product below the floor?
            let mut p = tr_in;
            let mut below = f32::INFINITY;
            sweep_sorted(ray_scale, start, t_max, all, |s| {
                if s.t < lo {
                    return true;
                }
                p *= 1.0 - alpha(s);
                if p < floor {
                    below = s.t;
                    return false;
                }
                true
            });
            if below < f32::INFINITY {
                // Two margins past it, so that the surface itself is before `cut − m`.
                let c = (below + 2.0 * margin(below)).max(lo + 3.0 * margin(lo));
                if c < *bound {
                    *bound = c;
                    cut = c;
                }
            }
        });
        // `cut` is the smallest bound the traversal ran to: everything overlapping
        // `start..cut` was collected, so every surface before `certain` is final.
        let certain = if cut < t_max {
            cut - margin(cut)
        } else {
            f32::INFINITY
        };
        if all.is_empty() {
            if certain == f32::INFINITY {
                scratch.stopped_last = false;
                return tr;
            }
        } else {
            let mut zero = false;
            sweep_sorted(ray_scale, start, t_max, all, |s| {
                if s.t < lo {
                    return true;
                }
                if s.t >= certain {
                    return false;
                }
                tr *= 1.0 - alpha(s);
                if tr < floor {
                    zero = true;
                    return false;
                }
                true
            });
            if zero {
                return 0.0;
            }
            if certain == f32::INFINITY {
                scratch.stopped_last = false;
                return tr;
            }
        }
        lo = certain;
        start = certain - margin(certain);
    }
}

/// The exterior surfaces of `t_min < t < t_max` front to back, as [`Scene::surfaces`] in
/// [`SurfaceMode::Sweep`] gives them, from windows of collected pieces as in
/// [`transmittance_collected`]: each window's traversal is cut once the pieces seen so far hold
/// `budget` surfaces past its start (the first window's budget is what the last ray its caller
/// stopped on this scratch used, or 24; the next ones double it), and its surfaces before the
/// cut are final.
pub(crate) fn surfaces_windowed<S: PieceSource, F: FnMut(SurfaceHit) -> bool>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    scratch: &mut SurfaceScratch,
    mut visit: F,
) {
    let ray_scale = ray.origin.abs().max_element();
    let r_tol = scene.radius_bound() * TOL_R;
    let margin = |t: f32| 8.0 * ((ray_scale + t.abs()) * TOL_T + r_tol);
    // Enough for the last ray that saturated, or a generous default: a ray with fewer surfaces
    // than the budget is then one window, as the CSG collection is.
    let mut budget = match scratch.stopped_at {
        0 => 24,
        n => n + 2,
    };
    let all = &mut scratch.all;
    let (mut lo, mut start) = (t_min, t_min);
    let mut visited = 0u32;
    let stopped_any = loop {
        all.clear();
        let mut cut = t_max;
        let mut next_check = (budget as usize / 2).max(2);
        scene.front_to_back(ray, start, t_max, |first, count, bound| {
            let seen = all.len();
            scene.leaf_pieces(ray, start, *bound, first, count, all);
            insert_sorted(all, seen);
            if all.len() < next_check {
                return;
            }
            next_check = all.len() + (all.len() / 2).max(2);
            let (mut n, mut at) = (0u32, f32::INFINITY);
            sweep_sorted(ray_scale, start, t_max, all, |s| {
                if s.t < lo {
                    return true;
                }
                n += 1;
                if n >= budget {
                    at = s.t;
                    return false;
                }
                true
            });
            if at < f32::INFINITY {
                let c = (at + 2.0 * margin(at)).max(lo + 3.0 * margin(lo));
                if c < *bound {
                    *bound = c;
                    cut = c;
                }
            }
        });
        let certain = if cut < t_max {
            cut - margin(cut)
        } else {
            f32::INFINITY
        };
        let mut stopped = false;
        if !all.is_empty() {
            sweep_sorted(ray_scale, start, t_max, all, |s| {
                if s.t < lo {
                    return true;
                }
                if s.t >= certain {
                    return false;
                }
                visited += 1;
                if !visit(s) {
                    stopped = true;
                    return false;
                }
                true
            });
        }
        if stopped || certain == f32::INFINITY {
            break stopped;
        }
        lo = certain;
        start = certain - margin(certain);
        budget = budget.saturating_mul(2);
    };
    if stopped_any {
        scratch.stopped_at = visited;
    }
    scratch.stopped_last = stopped_any;
}

/// Moves the pieces `all[from..]` (one leaf's, just pushed) into place in `all[..from]`,
/// which is in [`sweep_collected`]'s order (increasing entry, the id breaking ties), so that
/// all of `all` is: an insertion from the back. The windows' traversal visits the leaves front
/// to back by box, so a new piece rarely moves far, and the sorted pieces are ready for every
/// budget check and the window's sweep without a sort (the order is total, so the result is
/// the one the sort gave).
#[inline]
fn insert_sorted(all: &mut [Pending], from: usize) {
    for i in from..all.len() {
        let p = all[i];
        let mut j = i;
        // "Greater" is "earlier" (`Pending`'s `Ord`).
        while j > 0 && p > all[j - 1] {
            all[j] = all[j - 1];
            j -= 1;
        }
        all[j] = p;
    }
}

/// The sweep over intervals already sorted by [`sweep_collected`]'s order.
#[inline]
fn sweep_sorted<F: FnMut(SurfaceHit) -> bool>(
    ray_scale: f32,
    t_min: f32,
    t_max: f32,
    sorted: &[Pending],
    visit: F,
) {
    let mut sw = Sweep {
        t_min,
        t_max,
        ray_scale,
        open: None,
        visit,
        stopped: false,
    };
    for &p in sorted {
        sw.take(p);
        if sw.stopped {
            return;
        }
    }
    if let Some((end, id, _)) = sw.open {
        sw.close(end, id);
    }
}
