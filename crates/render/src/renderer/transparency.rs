//! Front-to-back compositing through transparent tubes, shared by the renderers.
//!
//! Each exterior surface of the union (entries and exits alike: a transparent tube seen side on
//! shows its front wall and, through it, its back wall) has an opacity `α = α_point · opacity`.
//! Composited front to back, `C += T α c`, `T *= 1 − α`, so `n` surfaces of equal `α` leave
//! `T = (1 − α)ⁿ` and the pixel's alpha is `1 − (1 − α)ⁿ`. The surfaces come from
//! [`Scene::surfaces`], which never reports an interior surface (joints, bifurcations, crossing
//! tubes), so there are no seams.
//!
//! The default sweep stops once `T` falls below [`T_MIN`] (what remains could change an 8-bit
//! pixel by at most a quarter of a step); the paper's CSG mode composites every surface, as the
//! paper does. Shadow and AO rays need only the product of `1 − α` over the surfaces they
//! cross, in any order: in sweep mode [`Traceable::transmittance`] gives it (the tube scene
//! without an ordered traversal), in CSG mode the surfaces are walked as for a primary ray.
//!
//! **A medium** (a volume, [`Traceable::has_medium`]) is composited between the surfaces: the
//! piece of the ray from the camera (or the previous surface) to each surface is marched
//! ([`Traceable::march`]) and added before that surface, `C += T C_seg`, `T *= T_seg`, and the
//! piece after the last surface is marched to the volume's end; each piece ends exactly at its
//! surface. A scene with a medium always takes this path, even when every tube is opaque (the
//! medium in front of an opaque surface still shows); a closest-hit probe spares the ordered
//! sweep on rays with no surface or an opaque first one ([`layers_medium`]). Shadow and AO
//! rays multiply their transmittance by the medium's, marched at the medium's coarser step
//! after the surfaces (not at all when an opaque surface blocks them: [`transmittance`]).
//! The sampling offset of the march is a fresh uniform number per pixel sample
//! ([`pixel_jitter`]), so progressive frames average the sampling positions away.
//!
//! **Depth AOV** with a medium: the first surface, or the first march sample where the pixel's
//! accumulated opacity passes [`DEPTH_OPACITY`], whichever is nearer (normal 0 there, albedo the
//! mean colour of the volume up to that point).
//!
//! Scratch buffers live in thread-locals: the renderers run on rayon's pool, and a buffer per
//! thread is reused for every ray it traces. There are two, because a scivis sample traces
//! shadow rays while it holds the primary ray's layers.

use gtubes_math::{Ray, Vec3};
use gtubes_scene::{Hit, MarchQuery, Span, SurfaceMode, SurfaceScratch, Traceable};
use std::cell::RefCell;

/// Transmittance below which the sweep stops: 2⁻¹⁰, a quarter of an 8-bit step of white.
pub const T_MIN: f32 = 1.0 / 1024.0;

/// Accumulated opacity of a volume at which the depth AOV is taken (module docs).
pub const DEPTH_OPACITY: f32 = 0.5;

/// The march request of a primary (`coarse` false) or a shadow/AO segment.
#[inline]
pub(crate) fn march_query(jitter: f32, tr_in: f32, coarse: bool) -> MarchQuery {
    MarchQuery {
        jitter,
        tr_in,
        tr_floor: T_MIN,
        depth_tr: 1.0 - DEPTH_OPACITY,
        coarse,
    }
}

/// The march offset of pixel sample (x, y, index): uniform in `[0, 1)`, from a generator of its
/// own, so scenes without a medium draw the same random numbers as before.
#[inline]
pub(crate) fn pixel_jitter(x: u32, y: u32, index: u32, seed: u64) -> f32 {
    crate::sampling::Rng::for_pixel(x, y, index, seed ^ 0x6A09_E667_F3BC_C909).f32()
}

/// A march offset for a secondary ray, hashed from its origin and direction (deterministic per
/// pixel sample like everything else, uncorrelated between neighbouring rays).
#[inline]
fn ray_jitter(ray: &Ray) -> f32 {
    let b = |x: f32| x.to_bits() as u64;
    let mut h = b(ray.origin.x)
        ^ b(ray.origin.y) << 21
        ^ b(ray.origin.z) << 42
        ^ b(ray.dir.x).rotate_left(13)
        ^ b(ray.dir.y).rotate_left(37);
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    (h >> 40) as f32 * (1.0 / 16_777_216.0)
}

/// How renderers treat opacity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Transparency {
    /// The exact sweep where anything is transparent, the plain closest hit otherwise.
    #[default]
    Auto,
    /// Always the exact sweep with early termination (even for opaque tubes).
    Exact,
    /// Always the paper's CSG: every interval collected, sorted, counted; no early stop.
    Csg,
    /// Ignore opacity: every tube opaque.
    Off,
}

impl Transparency {
    /// The surface mode to render with, or `None` for the opaque closest-hit path.
    pub(crate) fn resolve<S: Traceable>(self, scene: &S, opacity: f32) -> Option<SurfaceMode> {
        match self {
            Transparency::Auto if scene.has_transparency() || opacity < 1.0 => {
                Some(SurfaceMode::Sweep)
            }
            Transparency::Auto | Transparency::Off => None,
            Transparency::Exact => Some(SurfaceMode::Sweep),
            Transparency::Csg => Some(SurfaceMode::Csg),
        }
    }
}

thread_local! {
    static PRIMARY: RefCell<SurfaceScratch> = RefCell::new(SurfaceScratch::default());
    static SHADOW: RefCell<SurfaceScratch> = RefCell::new(SurfaceScratch::default());
}

/// Whether a surface can be opaque under the render-wide `opacity`: every surface's own
/// opacity is at most 1, so below 1 none can, and the closest-hit probe in front of the sweep
/// could only ever tell a miss, which the sweep's first window tells at the same cost (one
/// traversal that finds no piece). The probe is then skipped; the surfaces, and so the image,
/// are the same.
#[inline]
fn may_be_opaque(opacity: f32) -> bool {
    opacity >= 1.0
}

/// Calls `layer(hit, alpha, transmittance_before)` for each surface on the ray front to back
/// while the transmittance stays above [`T_MIN`] (always, in CSG mode); returns the
/// transmittance left.
///
/// `outside`: the ray starts outside every tube (a primary ray from a camera outside them).
/// Then, where a surface can be opaque ([`may_be_opaque`]), the sweep is preceded by a
/// closest-hit probe, exact by the argument of `link.rs`: the
/// closest surface of any piece is the union's first entry. A miss has no surfaces at all, and
/// an opaque first entry is the only surface that shows, so both end at closest-hit cost; only
/// rays that meet a transparent surface pay for the sweep. The CSG reference never probes.
#[inline]
pub(crate) fn layers<S: Traceable>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    mode: SurfaceMode,
    opacity: f32,
    outside: bool,
    mut layer: impl FnMut(&Hit, f32, f32),
) -> f32 {
    let stop = mode == SurfaceMode::Sweep;
    if stop && outside && may_be_opaque(opacity) {
        let Some(h) = scene.closest(ray, t_min, f32::INFINITY) else {
            return 1.0;
        };
        if h.alpha * opacity >= 1.0 {
            layer(&h, 1.0, 1.0);
            return 0.0;
        }
    }
    let mut tr = 1.0f32;
    PRIMARY.with_borrow_mut(|scratch| {
        scene.surfaces(ray, t_min, f32::INFINITY, mode, scratch, |s| {
            let h = scene.surface_record(ray, s);
            let a = h.alpha * opacity;
            if a > 0.0 {
                layer(&h, a, tr);
                tr *= 1.0 - a;
            }
            !(stop && tr < T_MIN)
        });
    });
    tr
}

/// What [`layers_medium`] hands out, front to back.
pub(crate) enum Layer<'a> {
    /// A surface with its opacity and the transmittance in front of it.
    Surface(&'a Hit, f32, f32),
    /// A marched piece of the medium and the transmittance in front of it.
    Medium(&'a Span, f32),
}

/// [`layers`] through a medium: each marched piece between the surfaces (module docs) and each
/// surface, front to back, as a [`Layer`].
///
/// `outside`: the ray starts outside every tube. Then, as in [`layers`], a closest-hit probe
/// comes first: with no surface at all the whole ray is one marched piece, and an opaque first
/// surface (tube or slice) is the only one that shows, behind the piece marched up to it; only
/// rays whose first surface is transparent pay for the ordered sweep. The medium in front of
/// the first surface is marched whatever that surface is.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn layers_medium<S: Traceable>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    mode: SurfaceMode,
    opacity: f32,
    outside: bool,
    jitter: f32,
    mut layer: impl FnMut(Layer),
) -> f32 {
    let stop = mode == SurfaceMode::Sweep;
    if stop && outside && may_be_opaque(opacity) {
        let first = scene.closest(ray, t_min, f32::INFINITY);
        let opaque = first.filter(|h| h.alpha * opacity >= 1.0);
        if first.is_none() || opaque.is_some() {
            let t_end = opaque.map_or(f32::INFINITY, |h| h.t);
            let m = scene.march(ray, t_min, t_end, &march_query(jitter, 1.0, false));
            layer(Layer::Medium(&m, 1.0));
            let tr = m.transmittance;
            return match opaque {
                Some(h) if tr >= T_MIN => {
                    layer(Layer::Surface(&h, 1.0, tr));
                    0.0
                }
                _ => tr,
            };
        }
    }
    let (mut tr, mut t_prev, mut done) = (1.0f32, t_min, false);
    PRIMARY.with_borrow_mut(|scratch| {
        scene.surfaces(ray, t_min, f32::INFINITY, mode, scratch, |s| {
            let m = scene.march(ray, t_prev, s.t, &march_query(jitter, tr, false));
            layer(Layer::Medium(&m, tr));
            tr *= m.transmittance;
            t_prev = s.t;
            if stop && tr < T_MIN {
                done = true;
                return false;
            }
            let h = scene.surface_record(ray, s);
            let a = h.alpha * opacity;
            if a > 0.0 {
                layer(Layer::Surface(&h, a, tr));
                tr *= 1.0 - a;
            }
            done = stop && tr < T_MIN;
            !done
        });
    });
    if !done {
        let m = scene.march(ray, t_prev, f32::INFINITY, &march_query(jitter, tr, false));
        layer(Layer::Medium(&m, tr));
        tr *= m.transmittance;
    }
    tr
}

/// Stochastic transparency for the path tracer: walks the surfaces front to back and stops at
/// each with probability `α` (a surface of opacity 1 always stops it). The expected result is
/// what [`layers`] composites, `Σ T α L`, without branching the path. The probe of [`layers`]
/// applies to rays that start outside every tube. Draws no random number at an opaque surface,
/// so opaque scenes trace the same paths as without transparency.
pub(crate) fn choose<S: Traceable>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    mode: SurfaceMode,
    opacity: f32,
    outside: bool,
    rng: &mut crate::sampling::Rng,
) -> Option<Hit> {
    if mode == SurfaceMode::Sweep && outside && may_be_opaque(opacity) {
        let h = scene.closest(ray, t_min, f32::INFINITY)?;
        if h.alpha * opacity >= 1.0 {
            return Some(h);
        }
    }
    let mut chosen = None;
    PRIMARY.with_borrow_mut(|scratch| {
        scene.surfaces(ray, t_min, f32::INFINITY, mode, scratch, |s| {
            let h = scene.surface_record(ray, s);
            let a = h.alpha * opacity;
            if a >= 1.0 || (a > 0.0 && rng.f32() < a) {
                chosen = Some(h);
                return false;
            }
            true
        });
    });
    chosen
}

/// Transmittance of the segment `t_min < t < t_max` of `ray`: the product of `1 − α` over the
/// surfaces it crosses and of the medium's transmittance (0 once below [`T_MIN`] in sweep mode).
///
/// The surfaces come first: an opaque one makes the product 0 whatever the medium does, so
/// a shadow or AO ray that an opaque tube blocks marches nothing; through transparent ones the
/// march starts with their transmittance in front of it and stops at the floor as soon as the
/// product would. Either order gives the same product (the march's early stop only ever cuts a
/// product that ends below [`T_MIN`], which is 0 here).
#[inline]
pub(crate) fn transmittance<S: Traceable>(
    scene: &S,
    ray: &Ray,
    t_min: f32,
    t_max: f32,
    mode: SurfaceMode,
    opacity: f32,
) -> f32 {
    let stop = mode == SurfaceMode::Sweep;
    let mut tr = 1.0f32;
    if stop {
        // Only the product is needed, in any order (`Traceable::transmittance`).
        tr = SHADOW.with_borrow_mut(|scratch| {
            scene.transmittance(ray, t_min, t_max, opacity, T_MIN, scratch)
        });
    } else {
        SHADOW.with_borrow_mut(|scratch| {
            scene.surfaces(ray, t_min, t_max, mode, scratch, |s| {
                tr *= 1.0 - scene.surface_alpha(ray, s) * opacity;
                true
            });
        });
    }
    if tr == 0.0 {
        return 0.0;
    }
    if scene.has_medium() {
        // In CSG mode nothing is cut at the floor: the march sees only its own transmittance.
        let tr_in = if stop { tr } else { 1.0 };
        let q = march_query(ray_jitter(ray), tr_in, true);
        tr *= scene.march(ray, t_min, t_max, &q).transmittance;
        if stop && tr < T_MIN {
            return 0.0;
        }
    }
    tr
}

/// Exterior surfaces the ray crosses (entries plus exits), for the `--surface-count` AOV.
pub(crate) fn count<S: Traceable>(scene: &S, ray: &Ray, mode: SurfaceMode) -> u32 {
    PRIMARY.with_borrow_mut(|scratch| scene.surface_count(ray, 0.0, f32::INFINITY, mode, scratch))
}

/// A primary ray's pixel through transparent tubes: `Σ T α shade(surface)` over the
/// surfaces front to back, plus the transmittance left times the background; the AOVs come
/// from the first surface that is not fully clear. Shared by the ray caster and scivis, which
/// differ only in `shade`.
///
/// With a medium the march segments are added between the surfaces (module docs), at the
/// sampling offset `jitter()` (called only then).
#[inline]
pub(crate) fn composite<S: Traceable>(
    scene: &S,
    ray: &Ray,
    mode: SurfaceMode,
    s: &super::Setup,
    jitter: impl FnOnce() -> f32,
    mut shade: impl FnMut(&Hit) -> Vec3,
) -> super::PixelSample {
    let mut out = super::PixelSample::miss(s.background);
    let mut sum = Vec3::ZERO;
    if scene.has_medium() {
        let tr = layers_medium(
            scene,
            ray,
            0.0,
            mode,
            s.opacity,
            s.camera_outside,
            jitter(),
            |l| match l {
                Layer::Surface(h, a, t) => {
                    sum += shade(h) * (a * t);
                    if out.depth == f32::INFINITY {
                        out.depth = h.t;
                        out.normal = h.normal;
                        out.albedo = Vec3::from(h.color);
                    }
                }
                Layer::Medium(m, t) => {
                    sum += Vec3::from(m.color) * t;
                    if out.depth == f32::INFINITY && m.t_depth < f32::INFINITY {
                        out.depth = m.t_depth;
                        out.albedo = Vec3::from(m.color) / (1.0 - m.transmittance).max(1e-6);
                    }
                }
            },
        );
        out.rgb = sum + s.background * tr;
        out.alpha = 1.0 - tr;
        return out;
    }
    let tr = layers(
        scene,
        ray,
        0.0,
        mode,
        s.opacity,
        s.camera_outside,
        |h, a, t| {
            sum += shade(h) * (a * t);
            if out.depth == f32::INFINITY {
                out.depth = h.t;
                out.normal = h.normal;
                out.albedo = Vec3::from(h.color);
            }
        },
    );
    out.rgb = sum + s.background * tr;
    out.alpha = 1.0 - tr;
    out
}

/// True when `origin` lies inside some tube: the first surface a ray from it meets is an exit.
pub(crate) fn inside<S: Traceable>(scene: &S, origin: Vec3) -> bool {
    let ray = Ray::new(origin, Vec3::new(0.267, 0.535, 0.802));
    let mut inside = false;
    SHADOW.with_borrow_mut(|scratch| {
        scene.surfaces(&ray, 0.0, f32::INFINITY, SurfaceMode::Sweep, scratch, |s| {
            inside = !s.entering;
            false
        });
    });
    inside
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Sphere;
    use gtubes_scene::{Scene, WithVolume};
    use gtubes_tubes::TubeSet;
    use gtubes_volume::{Affine, Medium, MediumOptions, TransferFunction, Volume, Voxels};
    use std::sync::Arc;

    /// 40³ voxels of 1 mm (box [−20, 20]³), opacity `alpha` per mm everywhere, around a
    /// tube of radius 2 along y through the origin with opacity `tube_alpha`.
    fn scene(alpha: f32, tube_alpha: f32) -> WithVolume<Scene> {
        let n = 40u32;
        let a = Affine([
            [1.0, 0.0, 0.0, -19.5],
            [0.0, 1.0, 0.0, -19.5],
            [0.0, 0.0, 1.0, -19.5],
        ]);
        let v = Volume::new([n; 3], Voxels::U8(vec![200; 64_000]), a, 1.0, 0.0).unwrap();
        let tf = TransferFunction::new((0.0, 255.0), 1.0, |_| [0.5; 3], move |_| alpha).unwrap();
        let m = Medium::new(Arc::new(v), tf, MediumOptions::default());
        let (p, q) = (Vec3::new(0.0, -30.0, 0.0), Vec3::new(0.0, 30.0, 0.0));
        let set = TubeSet::new(vec![Sphere::new(p, 2.0), Sphere::new(q, 2.0)], &[-1, 0])
            .unwrap()
            .with_opacity(vec![tube_alpha; 2])
            .unwrap();
        WithVolume::new(Scene::build(&set), m, true, Vec::new()).unwrap()
    }

    #[test]
    fn shadow_transmittance_is_the_product_of_surfaces_and_medium() {
        // Along x through the tube (its two walls) and 40 mm of medium; beside it, medium only.
        let through = Ray::new(Vec3::new(-30.0, 0.0, 0.5), Vec3::X);
        let beside = Ray::new(Vec3::new(-30.0, 0.0, 5.0), Vec3::X);
        let medium_tr = |alpha: f32| (1.0 - alpha as f64).powi(40);
        for mode in [SurfaceMode::Sweep, SurfaceMode::Csg] {
            for (tube_alpha, alpha) in [(0.3f32, 0.02f32), (0.6, 0.01), (1.0, 0.02), (0.3, 0.0)] {
                let s = scene(alpha, tube_alpha);
                let walls = ((1.0 - tube_alpha) as f64).powi(2);
                let got = transmittance(&s, &through, 0.0, 60.0, mode, 1.0) as f64;
                let want = walls * medium_tr(alpha);
                assert!(
                    (got - want).abs() <= 1e-3 * want + 1e-7,
                    "{mode:?} tube {tube_alpha} medium {alpha}: {got} vs {want}"
                );
                let got = transmittance(&s, &beside, 0.0, 60.0, mode, 1.0) as f64;
                let want = medium_tr(alpha);
                assert!(
                    (got - want).abs() <= 1e-3 * want,
                    "{mode:?} beside: {got} vs {want}"
                );
                // A segment that ends before the medium sees neither.
                assert_eq!(transmittance(&s, &through, 0.0, 5.0, mode, 1.0), 1.0);
            }
            // Each factor above the floor, their product below it: 0 in sweep mode only.
            let s = scene(0.07, 0.9);
            let want = 0.01 * medium_tr(0.07);
            assert!(want < T_MIN as f64 && medium_tr(0.07) > T_MIN as f64);
            let got = transmittance(&s, &through, 0.0, 60.0, mode, 1.0) as f64;
            match mode {
                SurfaceMode::Sweep => assert_eq!(got, 0.0),
                _ => assert!((got - want).abs() <= 1e-3 * want, "{got} vs {want}"),
            }
        }
    }
}
