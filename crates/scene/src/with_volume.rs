//! [`WithVolume`]: any scene plus a volume (a medium marched between its surfaces) and slices
//! through that volume (surfaces of their own), as one [`Traceable`].
//!
//! The wrapper adds to the inner scene, whatever it is (tubes, a mesh, a composite of both):
//!
//! * **Slices** are surfaces: [`Traceable::closest`] is the nearer of the inner hit and the
//!   nearest slice crossing; [`Traceable::surfaces`] merges the slice crossings (at most one per
//!   slice along a ray, [`SLICE_SLOTS`] slices at most, kept on the stack) into the inner
//!   scene's stream by `t`, so a tube that crosses a slice is cut exactly where it crosses it
//!   and a transparent slice composites in depth order with transparent tubes. A slice's
//!   [`SurfaceHit::slot`] is `u32::MAX − i` (the inner scene's slots must stay below
//!   `u32::MAX − SLICE_SLOTS`, as every scene's do), its material id is the inner scene's
//!   [`Traceable::material_count`] (one more material: the renderers' list needs an entry for
//!   it), its normal faces the ray's origin.
//! * **The volume** is a medium ([`Traceable::has_medium`], [`Traceable::march`]): the renderers
//!   march it between consecutive surfaces. It can be hidden ([`WithVolume::set_show_volume`])
//!   while the slices stay.
//! * **Clips** of the inner scene that cut the volume ([`Traceable::medium_intervals`]: the
//!   world's clips with `on=all` or `on=volume`) cut the march: only the visible pieces of each
//!   segment are marched, their spans composited front to back; a slice crossing outside them
//!   is not drawn (a slice is clipped like an open surface).
//! * **Secondary rays** see the inner scene's [`Traceable::for_secondary_rays`] view (the
//!   world's unclipped twin with `--clip-shadows whole`) with the same volume and slices, once
//!   that view is given with [`WithVolume::with_secondary`].

use gtubes_geom::Surface;
use gtubes_math::{Aabb, Ray};
use gtubes_volume::{MarchQuery, Medium, Slice, Span};

use crate::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

/// Most slices one [`WithVolume`] holds.
pub const SLICE_SLOTS: usize = 16;

/// A scene with a volume and slices (module docs). Cloning clones the inner scene (cheap for
/// a world, whose members are shared) and the medium (its voxels are shared).
#[derive(Clone)]
pub struct WithVolume<S> {
    inner: S,
    medium: Medium,
    show_volume: bool,
    slices: Vec<Slice>,
    /// The same volume and slices around the inner scene's secondary-ray view.
    secondary: Option<Box<WithVolume<S>>>,
}

impl<S: Traceable> WithVolume<S> {
    /// `inner` with the volume of `medium` (shown when `show_volume`) and `slices` through it;
    /// `None` when there are more than [`SLICE_SLOTS`] slices.
    pub fn new(inner: S, medium: Medium, show_volume: bool, slices: Vec<Slice>) -> Option<Self> {
        (slices.len() <= SLICE_SLOTS).then_some(WithVolume {
            inner,
            medium,
            show_volume,
            slices,
            secondary: None,
        })
    }

    /// Lets secondary rays see `inner_secondary` (an owned copy of what the inner scene's
    /// [`Traceable::for_secondary_rays`] returns, when that is not the inner scene itself) with
    /// the same volume and slices. Without it secondary rays see `self`.
    pub fn with_secondary(mut self, inner_secondary: S) -> Self {
        self.secondary = Some(Box::new(WithVolume {
            inner: inner_secondary,
            medium: self.medium.clone(),
            show_volume: self.show_volume,
            slices: self.slices.clone(),
            secondary: None,
        }));
        self
    }

    /// The wrapped scene.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    /// The volume and its transfer function.
    pub fn medium(&self) -> &Medium {
        &self.medium
    }

    /// Replaces the medium (another transfer function, step or shading).
    pub fn set_medium(&mut self, medium: Medium) {
        if let Some(s) = &mut self.secondary {
            s.medium = medium.clone();
        }
        self.medium = medium;
    }

    /// Whether the volume is marched.
    pub fn show_volume(&self) -> bool {
        self.show_volume
    }

    /// Shows or hides the volume (the slices stay).
    pub fn set_show_volume(&mut self, show: bool) {
        if let Some(s) = &mut self.secondary {
            s.show_volume = show;
        }
        self.show_volume = show;
    }

    /// The slices.
    pub fn slices(&self) -> &[Slice] {
        &self.slices
    }

    /// Replaces slice `i` (moving it); false when there is no slice `i`.
    pub fn set_slice(&mut self, i: usize, s: Slice) -> bool {
        if let Some(x) = self.secondary.as_mut().and_then(|w| w.slices.get_mut(i)) {
            *x = s;
        }
        match self.slices.get_mut(i) {
            Some(x) => {
                *x = s;
                true
            }
            None => false,
        }
    }

    /// Whether a slice crossing at `t` lies in a piece the inner scene's clips keep.
    #[inline]
    fn visible(&self, ray: &Ray, t: f32) -> bool {
        let mut seen = false;
        self.inner
            .medium_intervals(ray, f32::NEG_INFINITY, f32::INFINITY, |a, b| {
                seen = a < t && t < b;
                !seen && b < t
            });
        seen
    }

    /// Slice `s`'s crossing in `(t_min, t_max)`, if it is drawn there.
    #[inline]
    fn slice_t(&self, s: &Slice, ray: &Ray, t_min: f32, t_max: f32) -> Option<f32> {
        s.hit(&self.medium, ray.origin, ray.dir, t_min, t_max)
            .filter(|&t| self.visible(ray, t))
    }

    #[inline]
    fn slice_of(slot: u32) -> Option<usize> {
        let i = u32::MAX - slot;
        ((i as usize) < SLICE_SLOTS).then_some(i as usize)
    }

    /// The shading record of slice `i` at `t`.
    fn slice_hit(&self, i: usize, ray: &Ray, t: f32) -> Hit {
        let s = &self.slices[i];
        let position = ray.at(t);
        let (color, alpha) = s.shade(&self.medium, position);
        let n = s.normal();
        Hit {
            t,
            position,
            normal: if n.dot(ray.dir) > 0.0 { -n } else { n },
            color,
            slot: u32::MAX - i as u32,
            u: 0.0,
            surface: Surface::Sphere,
            alpha,
            material: self.inner.material_count().min(u16::MAX as u32) as u16,
        }
    }

    /// The slice crossings in `(t_min, t_max)`, nearest first, into `out`; returns how many.
    #[inline]
    fn crossings(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut [(f32, u32); SLICE_SLOTS],
    ) -> usize {
        let mut n = 0;
        for (i, s) in self.slices.iter().enumerate() {
            if let Some(t) = self.slice_t(s, ray, t_min, t_max) {
                // Insertion into the sorted prefix (a few slices).
                let mut j = n;
                while j > 0 && out[j - 1].0 > t {
                    out[j] = out[j - 1];
                    j -= 1;
                }
                out[j] = (t, i as u32);
                n += 1;
            }
        }
        n
    }
}

impl<S: Traceable> Traceable for WithVolume<S> {
    fn bounds(&self) -> Aabb {
        let b = self.inner.bounds();
        if self.show_volume || !self.slices.is_empty() {
            b.union(&self.medium.bounds())
        } else {
            b
        }
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let h = self.inner.closest(ray, t_min, t_max);
        let mut t_lim = h.map_or(t_max, |h| h.t);
        let mut best = None;
        for (i, s) in self.slices.iter().enumerate() {
            if let Some(t) = self.slice_t(s, ray, t_min, t_lim) {
                t_lim = t;
                best = Some(i);
            }
        }
        match best {
            Some(i) => Some(self.slice_hit(i, ray, t_lim)),
            None => h,
        }
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.slices
            .iter()
            .any(|s| self.slice_t(s, ray, t_min, t_max).is_some())
            || self.inner.occluded(ray, t_min, t_max)
    }

    /// A slice left outward is a plane: the ray never meets it again, so the other slices and
    /// the inner scene's query (its own pieces, a slice's slot matching none) answer.
    #[inline]
    fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        self.slices
            .iter()
            .enumerate()
            .any(|(i, s)| u32::MAX - i as u32 != slot && self.slice_t(s, ray, 0.0, t_max).is_some())
            || self.inner.occluded_leaving(ray, t_max, slot, surface)
    }

    fn has_transparency(&self) -> bool {
        self.inner.has_transparency()
            || self.show_volume
            || self.slices.iter().any(|s| !s.is_opaque())
    }

    fn material_count(&self) -> u32 {
        self.inner.material_count() + !self.slices.is_empty() as u32
    }

    fn surfaces_supported(&self) -> bool {
        self.inner.surfaces_supported()
    }

    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        mut visit: F,
    ) {
        let mut hits = [(0.0f32, 0u32); SLICE_SLOTS];
        let n = self.crossings(ray, t_min, t_max, &mut hits);
        let slice = |k: usize| SurfaceHit {
            t: hits[k].0,
            slot: u32::MAX - hits[k].1,
            surface: Surface::Sphere,
            entering: true,
        };
        if n == 0 {
            return self.inner.surfaces(ray, t_min, t_max, mode, scratch, visit);
        }
        let (mut next, mut stopped) = (0, false);
        self.inner
            .surfaces(ray, t_min, t_max, mode, scratch, |s: SurfaceHit| {
                while next < n && hits[next].0 < s.t {
                    next += 1;
                    if !visit(slice(next - 1)) {
                        stopped = true;
                        return false;
                    }
                }
                if !visit(s) {
                    stopped = true;
                    return false;
                }
                true
            });
        while !stopped && next < n {
            next += 1;
            stopped = !visit(slice(next - 1));
        }
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        match Self::slice_of(s.slot) {
            Some(i) if i < self.slices.len() => self.slice_hit(i, ray, s.t),
            _ => self.inner.surface_record(ray, s),
        }
    }

    #[inline]
    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        match Self::slice_of(s.slot) {
            Some(i) if i < self.slices.len() => self.slices[i].shade(&self.medium, ray.at(s.t)).1,
            _ => self.inner.surface_alpha(ray, s),
        }
    }

    /// The inner scene's transmittance times the slices' `1 − α` (a product needs no order;
    /// below `floor` anywhere means below it in the end, as the factors are at most 1).
    fn transmittance(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        opacity: f32,
        floor: f32,
        scratch: &mut SurfaceScratch,
    ) -> f32 {
        let mut tr = self
            .inner
            .transmittance(ray, t_min, t_max, opacity, floor, scratch);
        if tr == 0.0 || self.slices.is_empty() {
            return tr;
        }
        let mut hits = [(0.0f32, 0u32); SLICE_SLOTS];
        let n = self.crossings(ray, t_min, t_max, &mut hits);
        for &(t, i) in &hits[..n] {
            let a = self.slices[i as usize].shade(&self.medium, ray.at(t)).1;
            tr *= 1.0 - a * opacity;
        }
        if tr < floor {
            0.0
        } else {
            tr
        }
    }

    #[inline]
    fn has_medium(&self) -> bool {
        self.show_volume
    }

    #[inline]
    fn march(&self, ray: &Ray, t0: f32, t1: f32, q: &MarchQuery) -> Span {
        if !self.show_volume {
            return Span::EMPTY;
        }
        // The visible pieces, composited front to back: each piece starts with the
        // transmittance in front of it, so the floor and the depth threshold stay exact.
        let mut acc = Span::EMPTY;
        let mut first = true;
        self.inner.medium_intervals(ray, t0, t1, |a, b| {
            let (a, b) = (a.max(t0), b.min(t1));
            if a >= b {
                return true;
            }
            let tr = q.tr_in * acc.transmittance;
            let s = self
                .medium
                .march(ray.origin, ray.dir, a, b, &MarchQuery { tr_in: tr, ..*q });
            if first {
                acc = s;
                first = false;
            } else {
                for k in 0..3 {
                    acc.color[k] += acc.transmittance * s.color[k];
                }
                acc.transmittance *= s.transmittance;
                acc.t_depth = acc.t_depth.min(s.t_depth);
            }
            tr * s.transmittance >= q.tr_floor
        });
        acc
    }

    #[inline]
    fn for_secondary_rays(&self) -> &Self {
        self.secondary.as_deref().unwrap_or(self)
    }

    fn medium_intervals<F: FnMut(f32, f32) -> bool>(&self, ray: &Ray, t0: f32, t1: f32, visit: F) {
        self.inner.medium_intervals(ray, t0, t1, visit)
    }
}
