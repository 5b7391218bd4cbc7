//! gtubes-world: the tube scene in context — triangle meshes beside it, and clips that cut both.
//!
//! A [`World`] is the tube [`Scene`] plus up to [`MAX_MESHES`] context meshes
//! ([`ContextMesh`]: a file's triangles in `gtubes-mesh`'s BVH with watertight triangles, each
//! with its own colour, opacity and material) plus up to [`MAX_CLIPS`] clips ([`Clip`]:
//! planes, boxes and spheres, each cutting the members its [`Targets`] name). It implements
//! [`Traceable`] as `gtubes-scene`'s "Composing scenes" describes, so every renderer draws it:
//!
//! * `closest`: the nearer of the members' clipped closest hits; `occluded`: any member's.
//! * `surfaces`: the members' surfaces merged by `t`. The meshes' crossings (every triangle
//!   crossing, `gtubes-mesh`'s `trace.rs`) are buffered and sorted; the tube sweep streams
//!   with early termination and the buffered crossings are interleaved as it goes. So a
//!   transparent mesh composites exactly with transparent tubes: each surface once, in depth
//!   order.
//! * `slot` names the member in its top 4 bits ([`member_of`]): 0 the tubes (whose slots are
//!   unchanged), `k + 1` mesh `k`, 15 a cap. Material ids: the tubes keep theirs, mesh `k`
//!   takes `tube materials + k`.
//!
//! # Clipping
//!
//! For each ray and member, the clips that cut it leave a few visible intervals of `t`
//! ([`clip::Visible`]). Only surfaces inside them count. An **open** cut stops there: looking
//! into a cut tube shows its far inner wall (the union's exit surface). A **capped** cut
//! closes the solid at the clip boundary: the tube sweep knows where the ray is inside the
//! union of tubes (an exterior surface's sense; the first surface after a point is an exit
//! exactly when the point is inside), so where a visible interval starts inside the union the
//! cut face is a surface, and the caps are the exact cross-section of the union on the clip
//! boundary, with no inner walls where tubes overlap. A cap takes the colour, opacity and
//! material of the union's exit surface behind it (the nearest surface of the solid along the
//! ray, so the tube's own colour at the cut) and the clip's normal. Meshes are capped the same
//! way by their crossings' sense, which is only meaningful for closed, consistently wound
//! meshes.
//!
//! # Secondary rays
//!
//! By default shadow, AO and bounce rays see the clipped world, so a cut is lit as if the
//! removed part were gone. [`SecondaryRays::Whole`] lets them see the unclipped world instead
//! (through [`Traceable::for_secondary_rays`]): the removed part still casts its shadows, so
//! the inner wall of an open cut and a cap, which lie inside the removed solid's shadow, are
//! dark under direct light, which is what OSPRay shows (ospray#186).
//!
//! The tube-only path does not go through this crate: a front end with no meshes and no clips
//! renders the plain [`Scene`].
#![deny(missing_docs)]

pub mod clip;
mod mesh;

use std::cell::RefCell;
use std::sync::Arc;

use gtubes_geom::Surface;
use gtubes_math::{Aabb, Ray};
use gtubes_scene::{Hit, Scene, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

pub use clip::{Clip, ClipShape, Targets, MAX_CLIPS};
use clip::{End, Visible};
pub use mesh::{ContextMesh, MeshLook, DEFAULT_MESH_COLOR};

/// Most meshes a world holds (member tags 1..=14).
pub const MAX_MESHES: usize = 14;

const SHIFT: u32 = 28;
const LOW: u32 = (1 << SHIFT) - 1;
const CAP: u32 = 15;

/// The member a hit's `slot` belongs to: `Some(0)` the tubes, `Some(k + 1)` mesh `k`, `None`
/// a cap (see [`cap_of`]).
pub fn member_of(slot: u32) -> Option<usize> {
    match slot >> SHIFT {
        CAP => None,
        t => Some(t as usize),
    }
}

/// For a cap's `slot`: (member, clip index).
pub fn cap_of(slot: u32) -> Option<(usize, usize)> {
    (slot >> SHIFT == CAP).then_some((
        ((slot >> 20) & 0xff) as usize,
        ((slot >> 4) & 0xffff) as usize,
    ))
}

fn cap_slot(member: usize, e: End) -> u32 {
    CAP << SHIFT | (member as u32) << 20 | u32::from(e.clip) << 4 | u32::from(e.face)
}

/// What secondary rays see (crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SecondaryRays {
    /// The clipped world (default).
    #[default]
    Clipped,
    /// The whole, unclipped world.
    Whole,
}

/// Why a world cannot be built.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum WorldError {
    /// More meshes than slot tags.
    #[error("at most {MAX_MESHES} context meshes, {0} given")]
    TooManyMeshes(usize),
    /// More clips than the per-ray interval list holds.
    #[error("at most {MAX_CLIPS} clips, {0} given")]
    TooManyClips(usize),
    /// A clip's shape is unusable, or it names a mesh that is not there.
    #[error("clip {index}: {message}")]
    BadClip {
        /// 0-based clip index.
        index: usize,
        /// The problem.
        message: String,
    },
    /// A member has more primitives than the 28 slot bits address.
    #[error("{0} has more than 2^28 primitives, more than a world addresses")]
    TooLarge(String),
}

/// The tubes, context meshes and clips (crate docs). Cloning is cheap: the tube scene and the
/// meshes are shared.
#[derive(Clone)]
pub struct World {
    tubes: Arc<Scene>,
    meshes: Vec<Arc<ContextMesh>>,
    clips: Arc<[Clip]>,
    /// Per member (0 tubes, k + 1 mesh k), the clips that cut it.
    cuts: Vec<Vec<u16>>,
    /// The clips that cut a volume placed in the world (`gtubes_scene::WithVolume`).
    volume_cuts: Vec<u16>,
    tube_materials: u32,
    /// The unclipped twin secondary rays trace with [`SecondaryRays::Whole`].
    whole: Option<Box<World>>,
}

thread_local! {
    /// Buffers for the queries that get no scratch from the renderer (`closest` of a capped
    /// cut, cap records): allocated once per thread.
    static SCRATCH: RefCell<(SurfaceScratch, Vec<SurfaceHit>)> = RefCell::default();
}

impl World {
    /// Joins the tubes, meshes and clips. Errors name the clip or member at fault.
    pub fn new(
        tubes: Scene,
        meshes: Vec<ContextMesh>,
        clips: Vec<Clip>,
        secondary: SecondaryRays,
    ) -> Result<World, WorldError> {
        if meshes.len() > MAX_MESHES {
            return Err(WorldError::TooManyMeshes(meshes.len()));
        }
        for (k, m) in meshes.iter().enumerate() {
            if m.triangles() > LOW as usize {
                return Err(WorldError::TooLarge(format!("mesh {k}")));
            }
        }
        let meshes: Vec<Arc<ContextMesh>> = meshes.into_iter().map(Arc::new).collect();
        Self::join(Arc::new(tubes), meshes, clips, secondary)
    }

    /// The same meshes and clips around another tube scene (a rebuilt BVH: new radii or
    /// colours); nothing but the tubes is rebuilt.
    pub fn with_tubes(&self, tubes: Scene) -> Result<World, WorldError> {
        Self::join(
            Arc::new(tubes),
            self.meshes.clone(),
            self.clips.to_vec(),
            self.secondary(),
        )
    }

    /// The same tubes and meshes with other clips (a moved clip plane); no BVH is rebuilt.
    pub fn with_clips(&self, clips: Vec<Clip>) -> Result<World, WorldError> {
        Self::join(
            self.tubes.clone(),
            self.meshes.clone(),
            clips,
            self.secondary(),
        )
    }

    /// What secondary rays see.
    pub fn secondary(&self) -> SecondaryRays {
        if self.whole.is_some() {
            SecondaryRays::Whole
        } else {
            SecondaryRays::Clipped
        }
    }

    /// An owned copy of the world secondary rays trace when that is not `self` (the unclipped
    /// twin of [`SecondaryRays::Whole`]): what `gtubes_scene::WithVolume::with_secondary`
    /// takes.
    pub fn secondary_twin(&self) -> Option<World> {
        self.whole.as_deref().cloned()
    }

    fn join(
        tubes: Arc<Scene>,
        meshes: Vec<Arc<ContextMesh>>,
        clips: Vec<Clip>,
        secondary: SecondaryRays,
    ) -> Result<World, WorldError> {
        if clips.len() > MAX_CLIPS {
            return Err(WorldError::TooManyClips(clips.len()));
        }
        if tubes.points() > LOW as usize {
            return Err(WorldError::TooLarge("the tube scene".into()));
        }
        for (index, c) in clips.iter().enumerate() {
            c.check()
                .map_err(|message| WorldError::BadClip { index, message })?;
            if let Targets::Mesh(ks) = &c.targets {
                if let Some(k) = ks.iter().find(|&&k| k >= meshes.len()) {
                    let message = format!("names mesh {k}, but there are {}", meshes.len());
                    return Err(WorldError::BadClip { index, message });
                }
            }
        }
        let tube_materials = tubes.material_count();
        let members = 1 + meshes.len();
        let cuts = (0..members)
            .map(|m| {
                (0..clips.len() as u16)
                    .filter(|&c| clips[c as usize].targets.has(m))
                    .collect()
            })
            .collect();
        let whole = (secondary == SecondaryRays::Whole && !clips.is_empty()).then(|| {
            Box::new(World {
                tubes: tubes.clone(),
                meshes: meshes.clone(),
                clips: Arc::from(Vec::new()),
                cuts: vec![Vec::new(); members],
                volume_cuts: Vec::new(),
                tube_materials,
                whole: None,
            })
        });
        let volume_cuts = (0..clips.len() as u16)
            .filter(|&c| clips[c as usize].targets.has_volume())
            .collect();
        Ok(World {
            tubes,
            meshes,
            clips: Arc::from(clips),
            cuts,
            volume_cuts,
            tube_materials,
            whole,
        })
    }

    /// The tube scene.
    pub fn tubes(&self) -> &Scene {
        &self.tubes
    }

    /// The tube scene, shared.
    pub fn tubes_shared(&self) -> Arc<Scene> {
        self.tubes.clone()
    }

    /// The context meshes, in the order given.
    pub fn meshes(&self) -> impl Iterator<Item = &ContextMesh> {
        self.meshes.iter().map(|m| &**m)
    }

    /// The clips, in the order given.
    pub fn clips(&self) -> &[Clip] {
        &self.clips
    }

    /// A mesh hit or crossing record with its member's look and tag.
    #[inline]
    fn dress(&self, k: usize, mut h: Hit) -> Hit {
        let m = &self.meshes[k];
        h.alpha = m.look.opacity;
        h.material = (self.tube_materials as usize + k).min(u16::MAX as usize) as u16;
        h.slot |= ((k + 1) as u32) << SHIFT;
        h
    }

    /// Member `m`'s nearest hit in `(t0, t1)`, unclipped.
    #[inline]
    fn raw_closest(&self, m: usize, ray: &Ray, t0: f32, t1: f32) -> Option<Hit> {
        if m == 0 {
            self.tubes.closest(ray, t0, t1)
        } else {
            let h = self.meshes[m - 1].scene.closest(ray, t0, t1)?;
            Some(self.dress(m - 1, h))
        }
    }

    /// Member `m`'s first surface after `t` (untagged), for the inside test of a cap.
    fn first_surface(&self, m: usize, ray: &Ray, t: f32) -> Option<SurfaceHit> {
        let run = |s: &mut (SurfaceScratch, Vec<SurfaceHit>)| {
            if m == 0 {
                let mut first = None;
                self.tubes
                    .surfaces(ray, t, f32::INFINITY, SurfaceMode::Sweep, &mut s.0, |h| {
                        first = Some(h);
                        false
                    });
                first
            } else {
                self.meshes[m - 1]
                    .scene
                    .crossings(ray, t, f32::INFINITY, &mut s.1);
                s.1.first().copied()
            }
        };
        SCRATCH.with(|c| match c.try_borrow_mut() {
            Ok(mut s) => run(&mut s),
            Err(_) => run(&mut Default::default()),
        })
    }

    /// The record of member `m`'s surface `s` (untagged slot), dressed and tagged.
    fn member_record(&self, m: usize, ray: &Ray, s: SurfaceHit) -> Hit {
        if m == 0 {
            self.tubes.surface_record(ray, s)
        } else {
            let h = self.meshes[m - 1].scene.crossing_record(ray, s);
            self.dress(m - 1, h)
        }
    }

    /// The cap of member `m` at clip end `e`, given the solid's exit `behind` after it.
    fn cap_hit(&self, m: usize, ray: &Ray, e: End, behind: SurfaceHit) -> Hit {
        let r = self.member_record(m, ray, behind);
        let position = ray.at(e.t);
        let clip = &self.clips[e.clip as usize];
        Hit {
            t: e.t,
            position,
            normal: clip.normal_into_removed(position, e.face),
            color: r.color,
            slot: cap_slot(m, e),
            u: 0.0,
            surface: Surface::Sphere,
            alpha: r.alpha,
            material: r.material,
        }
    }

    fn capped(&self, e: End) -> bool {
        e.clip != End::NONE && self.clips[e.clip as usize].cap
    }

    /// Member `m`'s nearest surface in `(t_min, t_max)` with its clips applied. Where a
    /// visible interval starts at a clip, the ray may be inside the solid there, where the
    /// nearest piece hit can be an interior surface: the member's first exterior surface after
    /// the clip is taken instead (an exit: the far inner wall of an open cut, or the reason
    /// for a cap).
    fn member_closest(&self, m: usize, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let cuts = &self.cuts[m];
        if cuts.is_empty() {
            return self.raw_closest(m, ray, t_min, t_max);
        }
        let v = Visible::of(&self.clips, cuts, ray, t_min, t_max);
        for &(a, b) in v.intervals() {
            if a.clip == End::NONE {
                if let Some(h) = self.raw_closest(m, ray, a.t, b.t) {
                    return Some(h);
                }
            } else if let Some(s) = self.first_surface(m, ray, a.t) {
                if !s.entering && self.capped(a) {
                    return Some(self.cap_hit(m, ray, a, s));
                }
                if s.t < b.t {
                    return Some(self.member_record(m, ray, s));
                }
                // `s` is also the first surface after `b`.
                if !s.entering && self.capped(b) {
                    return Some(self.cap_hit(m, ray, b, s));
                }
                continue;
            }
            if self.capped(b) {
                if let Some(s) = self.first_surface(m, ray, b.t) {
                    if !s.entering {
                        return Some(self.cap_hit(m, ray, b, s));
                    }
                }
            }
        }
        None
    }
}

/// Clips one member's surface stream: drops surfaces outside the visible intervals and adds a
/// cap at each capped interval end where the next surface is an exit (crate docs).
struct Clipper {
    v: Visible,
    /// Next interval end to resolve: `2 i` the start of interval `i`, `2 i + 1` its end.
    next: usize,
    member: usize,
}

impl Clipper {
    fn end(&self, k: usize) -> End {
        let (a, b) = self.v.intervals()[k / 2];
        if k.is_multiple_of(2) {
            a
        } else {
            b
        }
    }

    /// Feeds surface `s` (tagged); `emit` returns false to stop. Returns false when stopped.
    #[inline]
    fn push(
        &mut self,
        w: &World,
        s: SurfaceHit,
        emit: &mut impl FnMut(SurfaceHit) -> bool,
    ) -> bool {
        let ends = 2 * self.v.intervals().len();
        while self.next < ends {
            let e = self.end(self.next);
            if e.t >= s.t {
                break;
            }
            if w.capped(e) && !s.entering {
                let cap = SurfaceHit {
                    t: e.t,
                    slot: cap_slot(self.member, e),
                    surface: Surface::Sphere,
                    entering: self.next.is_multiple_of(2),
                };
                if !emit(cap) {
                    return false;
                }
            }
            self.next += 1;
        }
        if self.v.contains(s.t) {
            return emit(s);
        }
        true
    }
}

impl Traceable for World {
    fn bounds(&self) -> Aabb {
        self.meshes
            .iter()
            .fold(self.tubes.bounds(), |b, m| b.union(&m.scene.bounds()))
    }

    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let mut best = self.member_closest(0, ray, t_min, t_max);
        for m in 1..=self.meshes.len() {
            let t1 = best.map_or(t_max, |h| h.t);
            if let Some(h) = self.member_closest(m, ray, t_min, t1) {
                best = Some(h);
            }
        }
        best
    }

    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        (0..=self.meshes.len()).any(|m| {
            if !self.cuts[m].is_empty() {
                self.member_closest(m, ray, t_min, t_max).is_some()
            } else if m == 0 {
                self.tubes.occluded(ray, t_min, t_max)
            } else {
                self.meshes[m - 1].scene.occluded(ray, t_min, t_max)
            }
        })
    }

    fn has_transparency(&self) -> bool {
        self.tubes.has_transparency() || self.meshes.iter().any(|m| m.look.opacity < 1.0)
    }

    fn material_count(&self) -> u32 {
        self.tube_materials + self.meshes.len() as u32
    }

    fn surfaces_supported(&self) -> bool {
        true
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
        if self.meshes.is_empty() && self.cuts[0].is_empty() {
            return self.tubes.surfaces(ray, t_min, t_max, mode, scratch, visit);
        }
        // The meshes' surfaces, clipped and tagged, buffered in depth order. The buffer is
        // moved out of the scratch (no allocation) since the tube sweep borrows the scratch.
        let mut buf = std::mem::take(scratch.collected());
        buf.clear();
        let mut stopped = false;
        SCRATCH.with(|c| {
            let mut own;
            let mut guard = c.try_borrow_mut();
            let tmp = match guard.as_mut() {
                Ok(s) => &mut s.1,
                Err(_) => {
                    own = Vec::new();
                    &mut own
                }
            };
            for k in 0..self.meshes.len() {
                let m = k + 1;
                self.meshes[k].scene.crossings(ray, t_min, t_max, tmp);
                let tag = |mut s: SurfaceHit| {
                    s.slot |= (m as u32) << SHIFT;
                    s
                };
                if self.cuts[m].is_empty() {
                    buf.extend(tmp.iter().map(|&s| tag(s)));
                } else {
                    let mut cl = Clipper {
                        v: Visible::of(&self.clips, &self.cuts[m], ray, t_min, t_max),
                        next: 0,
                        member: m,
                    };
                    for &s in tmp.iter() {
                        cl.push(self, tag(s), &mut |e| {
                            buf.push(e);
                            true
                        });
                    }
                }
            }
        });
        if self.meshes.len() > 1 {
            buf.sort_by(|a, b| a.t.total_cmp(&b.t));
        }
        let mut i = 0;
        {
            let buf = &buf;
            let mut emit = |e: SurfaceHit| {
                while i < buf.len() && buf[i].t < e.t {
                    if !visit(buf[i]) {
                        stopped = true;
                        return false;
                    }
                    i += 1;
                }
                if !visit(e) {
                    stopped = true;
                    return false;
                }
                true
            };
            if self.cuts[0].is_empty() {
                self.tubes
                    .surfaces(ray, t_min, t_max, mode, scratch, &mut emit);
            } else {
                let mut cl = Clipper {
                    v: Visible::of(&self.clips, &self.cuts[0], ray, t_min, t_max),
                    next: 0,
                    member: 0,
                };
                self.tubes.surfaces(ray, t_min, t_max, mode, scratch, |s| {
                    cl.push(self, s, &mut emit)
                });
            }
            if !stopped {
                while i < buf.len() {
                    if !visit(buf[i]) {
                        break;
                    }
                    i += 1;
                }
            }
        }
        *scratch.collected() = buf;
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        match s.slot >> SHIFT {
            0 => self.tubes.surface_record(ray, s),
            CAP => {
                let m = ((s.slot >> 20) & 0xff) as usize;
                let e = End {
                    t: s.t,
                    clip: ((s.slot >> 4) & 0xffff) as u16,
                    face: (s.slot & 0xf) as u8,
                };
                let behind = self.first_surface(m, ray, s.t);
                match behind {
                    Some(b) => self.cap_hit(m, ray, e, b),
                    None => {
                        // Rounding put the exit before the cap: shade the cap with the member's
                        // colour at its closest point instead.
                        let mut h = self
                            .raw_closest(m, ray, s.t - s.t.abs() * 1e-6 - 1e-6, f32::INFINITY)
                            .unwrap_or(Hit {
                                t: s.t,
                                position: ray.at(s.t),
                                normal: -ray.dir,
                                color: DEFAULT_MESH_COLOR,
                                slot: 0,
                                u: 0.0,
                                surface: Surface::Sphere,
                                alpha: 1.0,
                                material: 0,
                            });
                        h.t = s.t;
                        h.position = ray.at(s.t);
                        h.normal =
                            self.clips[e.clip as usize].normal_into_removed(h.position, e.face);
                        h.slot = s.slot;
                        h
                    }
                }
            }
            tag => {
                let untagged = SurfaceHit {
                    slot: s.slot & LOW,
                    ..s
                };
                let mut h = self.member_record(tag as usize, ray, untagged);
                h.slot = s.slot;
                h
            }
        }
    }

    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        match s.slot >> SHIFT {
            0 => self.tubes.surface_alpha(ray, s),
            CAP => self.surface_record(ray, s).alpha,
            tag => self.meshes[tag as usize - 1].look.opacity,
        }
    }

    fn for_secondary_rays(&self) -> &Self {
        self.whole.as_deref().unwrap_or(self)
    }

    /// The pieces the clips that cut the volume (`on=all`, `on=volume`) leave (crate docs).
    #[inline]
    fn medium_intervals<F: FnMut(f32, f32) -> bool>(
        &self,
        ray: &Ray,
        t0: f32,
        t1: f32,
        mut visit: F,
    ) {
        if self.volume_cuts.is_empty() {
            visit(t0, t1);
            return;
        }
        let v = Visible::of(&self.clips, &self.volume_cuts, ray, t0, t1);
        for &(a, b) in v.intervals() {
            if !visit(a.t, b.t) {
                return;
            }
        }
    }
}
