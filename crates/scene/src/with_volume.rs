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

use gtubes_geom::Surface;
use gtubes_math::{Aabb, Ray};
use gtubes_volume::{MarchQuery, Medium, Slice, Span};

use crate::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

/// Most slices one [`WithVolume`] holds.
pub const SLICE_SLOTS: usize = 16;

/// A scene with a volume and slices (module docs).
pub struct WithVolume<S> {
    inner: S,
    medium: Medium,
    show_volume: bool,
    slices: Vec<Slice>,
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
        })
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
        self.medium = medium;
    }

    /// Whether the volume is marched.
    pub fn show_volume(&self) -> bool {
        self.show_volume
    }

    /// Shows or hides the volume (the slices stay).
    pub fn set_show_volume(&mut self, show: bool) {
        self.show_volume = show;
    }

    /// The slices.
    pub fn slices(&self) -> &[Slice] {
        &self.slices
    }

    /// Replaces slice `i` (moving it); false when there is no slice `i`.
    pub fn set_slice(&mut self, i: usize, s: Slice) -> bool {
        match self.slices.get_mut(i) {
            Some(x) => {
                *x = s;
                true
            }
            None => false,
        }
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
            if let Some(t) = s.hit(&self.medium, ray.origin, ray.dir, t_min, t_max) {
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
            if let Some(t) = s.hit(&self.medium, ray.origin, ray.dir, t_min, t_lim) {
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
        self.slices.iter().any(|s| {
            s.hit(&self.medium, ray.origin, ray.dir, t_min, t_max)
                .is_some()
        }) || self.inner.occluded(ray, t_min, t_max)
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

    #[inline]
    fn has_medium(&self) -> bool {
        self.show_volume
    }

    #[inline]
    fn march(&self, ray: &Ray, t0: f32, t1: f32, q: &MarchQuery) -> Span {
        if !self.show_volume {
            return Span::EMPTY;
        }
        self.medium.march(ray.origin, ray.dir, t0, t1, q)
    }
}
