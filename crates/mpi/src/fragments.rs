//! Data-parallel rendering: each rank renders its brick ([`Clipped`](crate::Clipped)) on a
//! black background; the pixels it covered are its fragments (pixel index, depth, the
//! premultiplied colour and alpha of its part of the ray, normal, albedo: sparse, as IceT's
//! active pixels), and the fragments of a pixel are blended "over" in depth order
//! (sort-last), then over the background once.
//!
//! **Why depth order is brick order.** A fragment's depth is its first surface, which lies in
//! its brick's interval `[t0, t1)` of the ray; the bricks are convex and disjoint, so their
//! intervals along a ray are disjoint and the depths sort the fragments as the intervals.
//!
//! **Exactness.** Opaque: a fragment has alpha 1, so the nearest alone shows, bit for bit the
//! single-process pixel (ties to the lower rank, a stable sort). Transparent: a rank
//! composites its surfaces front to back from transmittance 1 and stops once its own
//! transmittance falls below [`T_MIN`]; the blend stops adding fragments once the pixel's
//! transmittance is below it. One process stops at the surface where the pixel's
//! transmittance crosses `T_MIN`; the blend keeps the rest of that surface's brick (up to its
//! own floor) and drops the bricks behind, as the one process does. The surfaces kept or
//! dropped differently all lie behind transmittance `T_MIN`, so each channel differs by at
//! most `T_MIN` times the brightest shade behind (2⁻¹⁰ of white: linear, so up to 3 sRGB
//! steps in a pixel that is nearly black, well under one step elsewhere), plus rounding of
//! the different association of the sums (a few ulps).
//!
//! **Compositing** ([`Compositing`]): either every rank sends all its fragments to rank 0,
//! which blends the whole image (a gather), or by direct send: pixels are owned by rank
//! `band % P` (bands of [`TILE`] rows, as image mode's), every rank sends each owner the
//! fragments of its pixels in one all-to-all exchange, the owners blend them and send the
//! blended pixels (sparse again) to rank 0. The gather puts all the blending on rank 0; direct
//! send shares it out and sends each fragment once plus the finished pixels once.

use gtubes_render::renderer::transparency::T_MIN;
use gtubes_render::renderer::TILE;
#[cfg(feature = "mpi")]
use gtubes_render::{Buffers, Camera, Traceable};
use gtubes_render::{Frame, RenderSettings, RendererKind};
use gtubes_tubes::TubeSet;
#[cfg(feature = "mpi")]
use std::time::Instant;

use crate::MpiError;
#[cfg(feature = "mpi")]
use crate::{Cluster, FrameStats};

/// Words per fragment: pixel index, depth, rgb, alpha, normal, albedo.
const WORDS: usize = 12;
/// Bytes per fragment on the wire.
pub const FRAGMENT_BYTES: usize = WORDS * 4;

/// How the ranks' fragments become the image (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Compositing {
    /// Every rank's fragments to rank 0, which blends them all.
    Gather,
    /// Fragments to the pixels' owners (bands round robin), blended there, then to rank 0.
    #[default]
    DirectSend,
}

/// `Ok` when data-parallel mode renders `settings` (exactly when opaque, within the bound of
/// the module docs when transparent), else why not. Accepted: the ray caster and
/// scivis, opaque or transparent (`--opacity`, per-point opacity, `--transparency
/// exact|csg`). Scivis's shadow and AO rays trace the rank's ghosts unclipped: the ghosts then
/// hold every link those rays can meet ([`secondary_reach`](crate::secondary_reach)), which is
/// also every link whose union's surfaces a transparent shadow or AO ray crosses; each
/// transparent surface draws its samples from a generator seeded by the pixel sample and its
/// distance (`gtubes_render`'s scivis), so a rank shades the surfaces of its brick as one
/// process does. Refused, with the reason:
/// * the path tracer: its bounces go anywhere, so every rank would need every link;
/// * more than one sample per pixel, or a time limit: a pixel's samples go through different
///   points of it, each would have to be composited on its own.
pub fn data_mode_support(settings: &RenderSettings) -> Result<(), String> {
    let mode = "--mpi-mode data";
    if settings.renderer == RendererKind::PathTracer {
        return Err(format!(
            "{mode} renders with the ray caster and scivis only: path-traced bounces go \
             anywhere in the scene, so every rank would need every link (use --mpi-mode image)"
        ));
    }
    if settings.spp != 1 || settings.time_limit.is_some() {
        return Err(format!(
            "{mode} composites one sample per pixel: give --spp 1 and no --time-limit (or use \
             --mpi-mode image)"
        ));
    }
    Ok(())
}

/// True when `set` has a point of opacity below 1 (as the scene stores it, in 16 bits).
pub fn set_is_transparent(set: &TubeSet) -> bool {
    set.opacity()
        .iter()
        .any(|&a| (a * 65535.0).round() < 65535.0)
}

/// The rank (of `size`) that blends pixel `p` of a frame `width` wide: the owner of its band
/// of [`TILE`] rows, round robin.
#[inline]
pub fn pixel_owner(p: usize, width: u32, size: usize) -> usize {
    (p / width as usize / TILE as usize) % size
}

/// This rank's covered pixels of `frame` (rendered on a black background), split by the rank
/// that blends them: `owner(pixel)` in `0..parts`. Each part is in ascending pixel order.
pub fn pack_fragments(frame: &Frame, parts: usize, owner: impl Fn(usize) -> usize) -> Vec<Vec<u8>> {
    let mut out = vec![Vec::new(); parts];
    for (p, (&d, &a)) in frame.depth.iter().zip(&frame.alpha).enumerate() {
        if !d.is_finite() && a <= 0.0 {
            continue;
        }
        let buf = &mut out[owner(p)];
        buf.extend_from_slice(&(p as u32).to_le_bytes());
        let words = [d]
            .into_iter()
            .chain(frame.rgb[3 * p..3 * p + 3].iter().copied())
            .chain([a])
            .chain(frame.normal[3 * p..3 * p + 3].iter().copied())
            .chain(frame.albedo[3 * p..3 * p + 3].iter().copied());
        for v in words {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// One fragment read off the wire.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Fragment {
    pixel: u32,
    depth: f32,
    rgb: [f32; 3],
    alpha: f32,
    normal: [f32; 3],
    albedo: [f32; 3],
}

impl Fragment {
    fn read(f: &[u8]) -> Fragment {
        let w = |k: usize| -> [u8; 4] { f[4 * k..4 * k + 4].try_into().expect("4 bytes") };
        let v = |k: usize| f32::from_le_bytes(w(k));
        Fragment {
            pixel: u32::from_le_bytes(w(0)),
            depth: v(1),
            rgb: [v(2), v(3), v(4)],
            alpha: v(5),
            normal: [v(6), v(7), v(8)],
            albedo: [v(9), v(10), v(11)],
        }
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.pixel.to_le_bytes());
        let words = [self.depth]
            .into_iter()
            .chain(self.rgb)
            .chain([self.alpha])
            .chain(self.normal)
            .chain(self.albedo);
        for v in words {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Blends the fragments of `pieces` (one per rank, in rank order, each in ascending pixel
/// order with at most one fragment per pixel, every pixel below `pixels` and accepted by
/// `mine`) per pixel, front to back by depth (ties to the lower rank), stopping once the
/// transmittance is below [`T_MIN`]: one fragment per covered pixel, ascending, as packed
/// bytes (the colour premultiplied, not yet over the background). A piece that breaks these
/// rules is [`MpiError::Garbled`].
pub fn blend_fragments(
    pieces: &[&[u8]],
    pixels: usize,
    mine: impl Fn(usize) -> bool,
) -> Result<Vec<u8>, MpiError> {
    for (rank, b) in pieces.iter().enumerate() {
        if !b.len().is_multiple_of(FRAGMENT_BYTES) {
            return Err(MpiError::Garbled {
                rank,
                bytes: b.len(),
            });
        }
    }
    let mut cursor = vec![0usize; pieces.len()];
    let mut prev = vec![None::<u32>; pieces.len()];
    let mut at: Vec<(Fragment, usize)> = Vec::with_capacity(pieces.len());
    let mut out = Vec::new();
    loop {
        // The lowest pixel any piece has next.
        let mut next: Option<u32> = None;
        for (r, b) in pieces.iter().enumerate() {
            if cursor[r] < b.len() {
                let p = u32::from_le_bytes(b[cursor[r]..cursor[r] + 4].try_into().expect("4"));
                next = Some(next.map_or(p, |n| n.min(p)));
            }
        }
        let Some(p) = next else { break };
        at.clear();
        for (r, b) in pieces.iter().enumerate() {
            if cursor[r] >= b.len() {
                continue;
            }
            let f = Fragment::read(&b[cursor[r]..cursor[r] + FRAGMENT_BYTES]);
            if f.pixel != p {
                continue;
            }
            let garbled = f.pixel as usize >= pixels
                || !mine(f.pixel as usize)
                || prev[r].is_some_and(|q| q >= f.pixel)
                || f.depth.is_nan();
            if garbled {
                return Err(MpiError::Garbled {
                    rank: r,
                    bytes: b.len(),
                });
            }
            prev[r] = Some(f.pixel);
            cursor[r] += FRAGMENT_BYTES;
            // Insertion by depth, after equal depths: a stable sort over ranks.
            let i = at.partition_point(|(g, _)| g.depth <= f.depth);
            at.insert(i, (f, r));
        }
        blend(&at).write(&mut out);
    }
    Ok(out)
}

/// One pixel's fragments, sorted front to back, blended "over" (module docs).
fn blend(sorted: &[(Fragment, usize)]) -> Fragment {
    let first = sorted[0].0;
    if sorted.len() == 1 {
        return first;
    }
    let (mut c, mut tr) = ([0f32; 3], 1f32);
    for (f, _) in sorted {
        if tr < T_MIN {
            break;
        }
        for (c, v) in c.iter_mut().zip(f.rgb) {
            *c += tr * v;
        }
        tr *= 1.0 - f.alpha;
    }
    Fragment {
        rgb: c,
        alpha: 1.0 - tr,
        ..first
    }
}

/// Writes blended fragments (`bytes`, from `rank`) into `frame`, over `background`: the frame
/// must hold the background everywhere beforehand ([`clear_frame`]).
pub fn place_fragments(
    frame: &mut Frame,
    rank: usize,
    bytes: &[u8],
    background: [f32; 3],
) -> Result<(), MpiError> {
    let garbled = || MpiError::Garbled {
        rank,
        bytes: bytes.len(),
    };
    if !bytes.len().is_multiple_of(FRAGMENT_BYTES) {
        return Err(garbled());
    }
    let n = frame.depth.len();
    for b in bytes.chunks_exact(FRAGMENT_BYTES) {
        let f = Fragment::read(b);
        let p = f.pixel as usize;
        if p >= n {
            return Err(garbled());
        }
        let tr = 1.0 - f.alpha;
        let rgb = [0, 1, 2].map(|k| f.rgb[k] + background[k] * tr);
        frame.rgb[3 * p..3 * p + 3].copy_from_slice(&rgb);
        frame.normal[3 * p..3 * p + 3].copy_from_slice(&f.normal);
        frame.albedo[3 * p..3 * p + 3].copy_from_slice(&f.albedo);
        frame.depth[p] = f.depth;
        frame.alpha[p] = f.alpha;
    }
    Ok(())
}

/// Sets every pixel of `frame` (kept at its size) to a miss on `background`, one sample.
pub fn clear_frame(frame: &mut Frame, background: [f32; 3]) {
    for px in frame.rgb.chunks_exact_mut(3) {
        px.copy_from_slice(&background);
    }
    frame.depth.fill(f32::INFINITY);
    frame.normal.fill(0.0);
    frame.albedo.fill(0.0);
    frame.alpha.fill(0.0);
    frame.samples = 1;
}

#[cfg(feature = "mpi")]
/// Renders this rank's brick (`scene`: the rank's [`Clipped`](crate::Clipped) primitives) and
/// composites the ranks' fragments (module docs) by `compositing`: `Some(frame)` at rank 0,
/// the single-process ray-cast image (bit for bit when opaque, within the module docs' bound
/// when transparent) when [`data_mode_support`] accepted the settings; `None` elsewhere.
/// Collective.
pub fn render_data<'b, S: Traceable>(
    cluster: &Cluster,
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    compositing: Compositing,
    buffers: &'b mut Buffers,
) -> Result<(Option<&'b Frame>, FrameStats), MpiError> {
    let (rank, size) = (cluster.rank(), cluster.size());
    let t0 = Instant::now();
    let black = RenderSettings {
        background: [0.0; 3],
        ..settings.clone()
    };
    let frame = gtubes_render::render_into(scene, cam, &black, buffers, |_, _| {});
    let render_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (w, n) = (frame.width, frame.depth.len());
    let mut bytes_sent = 0u64;
    let blended = match compositing {
        Compositing::Gather => {
            let mine = pack_fragments(frame, 1, |_| 0).pop().expect("one part");
            if rank == 0 {
                let got = cluster.gather(Vec::new())?.expect("rank 0 gathers");
                let pieces: Vec<&[u8]> = std::iter::once(&mine[..])
                    .chain(got.iter().skip(1).map(|b| &b[..]))
                    .collect();
                Some(blend_fragments(&pieces, n, |_| true)?)
            } else {
                bytes_sent += mine.len() as u64;
                cluster.gather(mine)?;
                None
            }
        }
        Compositing::DirectSend => {
            let parts = pack_fragments(frame, size, |p| pixel_owner(p, w, size));
            bytes_sent += parts
                .iter()
                .enumerate()
                .filter(|&(r, _)| r != rank)
                .map(|(_, b)| b.len() as u64)
                .sum::<u64>();
            let got = cluster.all_to_all(parts)?;
            let pieces: Vec<&[u8]> = got.iter().map(|b| &b[..]).collect();
            let mine = blend_fragments(&pieces, n, |p| pixel_owner(p, w, size) == rank)?;
            if rank == 0 {
                let got = cluster.gather(Vec::new())?.expect("rank 0 gathers");
                let mut all = mine;
                for b in got.iter().skip(1) {
                    all.extend_from_slice(b);
                }
                Some(all)
            } else {
                bytes_sent += mine.len() as u64;
                cluster.gather(mine)?;
                None
            }
        }
    };
    let frame = match blended {
        Some(bytes) => {
            let frame = buffers.frame_mut();
            clear_frame(frame, settings.background);
            place_fragments(frame, 0, &bytes, settings.background)?;
            Some(&*frame)
        }
        None => None,
    };
    let stats = FrameStats {
        render_s,
        composite_s: t1.elapsed().as_secs_f64(),
        bytes_sent,
    };
    Ok((frame, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(depth: &[f32], rgb: f32, alpha: &[f32]) -> Frame {
        let mut f = Frame::new(depth.len() as u32, 1);
        f.depth = depth.to_vec();
        f.alpha = alpha.to_vec();
        f.rgb = vec![rgb; 3 * depth.len()];
        f.normal = vec![rgb + 1.0; 3 * depth.len()];
        f
    }

    /// Opaque fragments: the nearest wins, ties to the earlier rank, misses untouched, and the
    /// colour is the fragment's bit for bit.
    #[test]
    fn nearest_opaque_fragment_wins() {
        let a = frame(&[2.0, f32::INFINITY, 5.0], 0.1, &[1.0, 0.0, 1.0]);
        let b = frame(&[1.0, f32::INFINITY, 5.0], 0.7, &[1.0, 0.0, 1.0]);
        let pa = pack_fragments(&a, 1, |_| 0).pop().unwrap();
        let pb = pack_fragments(&b, 1, |_| 0).pop().unwrap();
        assert_eq!(pa.len(), 2 * FRAGMENT_BYTES);
        let blended = blend_fragments(&[&pa, &pb], 3, |_| true).unwrap();
        let mut out = Frame::new(3, 1);
        let bg = [0.25, 0.5, 0.75];
        clear_frame(&mut out, bg);
        place_fragments(&mut out, 0, &blended, bg).unwrap();
        assert_eq!(out.depth, vec![1.0, f32::INFINITY, 5.0]);
        assert_eq!(&out.rgb[0..3], &[0.7; 3]);
        assert_eq!(&out.rgb[3..6], &bg);
        assert_eq!(&out.rgb[6..9], &[0.1; 3]);
        assert_eq!(&out.normal[6..9], &[1.1; 3]);
        assert_eq!(out.alpha, vec![1.0, 0.0, 1.0]);
    }

    /// Transparent fragments blend "over" in depth order, whatever the rank order, then over
    /// the background: two layers of alpha ½ and premultiplied colours.
    #[test]
    fn transparent_fragments_blend_over_in_depth_order() {
        // Rank 0 holds the far layer (premultiplied 0.2 at alpha 0.5), rank 1 the near one
        // (0.4 at alpha 0.5).
        let far = frame(&[4.0], 0.2, &[0.5]);
        let near = frame(&[1.0], 0.4, &[0.5]);
        let pf = pack_fragments(&far, 1, |_| 0).pop().unwrap();
        let pn = pack_fragments(&near, 1, |_| 0).pop().unwrap();
        let blended = blend_fragments(&[&pf, &pn], 1, |_| true).unwrap();
        let mut out = Frame::new(1, 1);
        let bg = [1.0, 0.0, 0.0];
        clear_frame(&mut out, bg);
        place_fragments(&mut out, 0, &blended, bg).unwrap();
        // C = 0.4 + 0.5 · 0.2 = 0.5, T = 0.25.
        let want = [0.5 + 0.25, 0.5, 0.5];
        for (got, want) in out.rgb.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{:?}", out.rgb);
        }
        assert_eq!(out.depth[0], 1.0);
        assert!((out.alpha[0] - 0.75).abs() < 1e-6);
        // Behind a pixel already opaque below the floor, nothing more is added.
        let dense = frame(&[0.5], 0.3, &[1.0 - T_MIN / 2.0]);
        let pd = pack_fragments(&dense, 1, |_| 0).pop().unwrap();
        let b = blend_fragments(&[&pf, &pd], 1, |_| true).unwrap();
        let f = Fragment::read(&b);
        assert_eq!(f.rgb, [0.3; 3]);
    }

    /// Direct send: every pixel has one owner, and blending each owner's share gives the
    /// gather's result; pieces that break the rules are refused as garbled.
    #[test]
    fn owners_split_and_garbled_pieces_are_refused() {
        let (w, h) = (5u32, 19u32);
        let n = (w * h) as usize;
        let mk = |seed: usize| {
            let mut f = Frame::new(w, h);
            for p in 0..n {
                if !(p * 7 + seed).is_multiple_of(3) {
                    f.depth[p] = ((p * 13 + seed * 5) % 11) as f32 + 1.0;
                    f.alpha[p] = 0.3;
                    f.rgb[3 * p] = 0.1 * seed as f32;
                }
            }
            f
        };
        let frames = [mk(1), mk(2), mk(3)];
        let whole: Vec<Vec<u8>> = frames
            .iter()
            .map(|f| pack_fragments(f, 1, |_| 0).pop().unwrap())
            .collect();
        let refs: Vec<&[u8]> = whole.iter().map(|b| &b[..]).collect();
        let gathered = blend_fragments(&refs, n, |_| true).unwrap();
        let size = 3;
        let split: Vec<Vec<Vec<u8>>> = frames
            .iter()
            .map(|f| pack_fragments(f, size, |p| pixel_owner(p, w, size)))
            .collect();
        let mut direct = Vec::new();
        for owner in 0..size {
            let refs: Vec<&[u8]> = split.iter().map(|s| &s[owner][..]).collect();
            direct.push(blend_fragments(&refs, n, |p| pixel_owner(p, w, size) == owner).unwrap());
        }
        let mut a = Frame::new(w, h);
        let mut b = Frame::new(w, h);
        clear_frame(&mut a, [0.5; 3]);
        clear_frame(&mut b, [0.5; 3]);
        place_fragments(&mut a, 0, &gathered, [0.5; 3]).unwrap();
        for d in &direct {
            place_fragments(&mut b, 0, d, [0.5; 3]).unwrap();
        }
        assert_eq!(a, b);
        assert!(a.hits() > n / 2);
        // Every band of TILE rows has one owner, spread over the ranks.
        let owners: Vec<usize> = (0..n).map(|p| pixel_owner(p, w, size)).collect();
        assert_eq!(owners[0], 0);
        assert_eq!(owners[(w * TILE) as usize], 1);
        assert_eq!(owners[(2 * w * TILE) as usize], 2);
        // A piece of the wrong length, a pixel out of the frame, not owned, or out of order.
        assert!(blend_fragments(&[&[0; 7]], n, |_| true).is_err());
        let mut bad = Vec::new();
        Fragment::read(&whole[0][..FRAGMENT_BYTES]).write(&mut bad);
        let twice = [bad.clone(), bad.clone()].concat();
        assert!(matches!(
            blend_fragments(&[&whole[0], &twice], n, |_| true),
            Err(MpiError::Garbled { rank: 1, .. })
        ));
        assert!(blend_fragments(&[&bad], 0, |_| true).is_err());
        assert!(blend_fragments(&[&bad], n, |_| false).is_err());
        assert!(place_fragments(&mut a, 2, &[0; 7], [0.0; 3]).is_err());
    }

    /// Data mode's pipeline without MPI: every brick rendered in turn through its clipped
    /// view on black, its fragments packed, all blended and placed over the background.
    /// `reach`: the ghosts hold what the secondary rays of `settings` meet (as the ranks'), or
    /// only the links that meet the brick. Returns the frame and how many pixels had
    /// fragments from more than one brick.
    fn bricks_frame(
        set: &TubeSet,
        parts: usize,
        cam: &gtubes_render::Camera,
        settings: &RenderSettings,
        reach: bool,
    ) -> (Frame, usize) {
        use crate::{secondary_reach, Bricks, Clipped};
        let bricks = Bricks::split(set, parts);
        let bounds = bricks.scene_bounds();
        let rays = secondary_reach(settings, cam, bounds);
        let black = RenderSettings {
            background: [0.0; 3],
            ..settings.clone()
        };
        let mut covered = vec![0u8; (cam.width * cam.height) as usize];
        let pieces: Vec<Vec<u8>> = (0..parts)
            .map(|k| {
                let prims = bricks.ghosts_reaching(set, k, if reach { &rays } else { &[] });
                let scene = gtubes_scene::Scene::build_subset(set, &prims, &Default::default());
                let materials = scene.material_count();
                let clipped = Clipped::new(&scene, bricks.brick(k), bounds, materials, false)
                    .with_unclipped_secondary_rays();
                let f = gtubes_render::render(&clipped, cam, &black);
                for (c, &a) in covered.iter_mut().zip(&f.alpha) {
                    *c += u8::from(a > 0.0);
                }
                pack_fragments(&f, 1, |_| 0).pop().expect("one part")
            })
            .collect();
        let refs: Vec<&[u8]> = pieces.iter().map(|b| &b[..]).collect();
        let blended = blend_fragments(&refs, covered.len(), |_| true).unwrap();
        let mut out = Frame::new(cam.width, cam.height);
        clear_frame(&mut out, settings.background);
        place_fragments(&mut out, 0, &blended, settings.background).unwrap();
        (out, covered.iter().filter(|&&c| c > 1).count())
    }

    /// Scivis through transparent tubes in data mode: the composited bricks are within one
    /// 8-bit step per channel of one process (each transparent surface draws its own samples,
    /// so a brick shades its surfaces as one process does; the ghosts hold the links that the
    /// shadow and AO rays cross), at 2 and 3 bricks, for a fitted and a near view (rays that
    /// start inside the bricks), the sweep and the CSG. Pixels see surfaces of several bricks,
    /// and without the ghosts of the secondary rays' reach the image differs: shadow and AO
    /// rays do cross brick faces through the transparent tubes.
    #[test]
    fn transparent_scivis_bricks_composite_to_one_process() {
        use gtubes_render::{Camera, Transparency};
        // The demo neuron with its tubes thickened (the command line widens thin tubes to a
        // pixel or so), so that many pixels see several surfaces.
        let mut set = gtubes_gen::demo_neuron(2);
        set.scale_radii(4.0).unwrap();
        let whole = gtubes_scene::Scene::build(&set);
        let fit = Camera::fit(whole.bounds(), 96, 72, 40.0);
        let c = whole.bounds().center();
        let eye = c + whole.bounds().extent() * gtubes_math::Vec3::new(0.15, 0.1, 0.3);
        let f64s = |v: gtubes_math::Vec3| [v.x as f64, v.y as f64, v.z as f64];
        let near = Camera::look_at(f64s(eye), f64s(c), [0.0, 1.0, 0.0], 60.0, 96, 72).unwrap();
        let base = RenderSettings {
            renderer: RendererKind::Scivis,
            opacity: 0.3,
            ao_samples: 2,
            spp: 1,
            background: [0.2, 0.3, 0.4],
            ..RenderSettings::default()
        };
        let csg = RenderSettings {
            transparency: Transparency::Csg,
            opacity: 0.5,
            ..base.clone()
        };
        for (name, cam, settings, parts) in [
            ("fit", &fit, &base, &[2, 3][..]),
            ("near", &near, &base, &[3][..]),
            ("csg", &fit, &csg, &[2][..]),
        ] {
            let want = gtubes_render::render(&whole, cam, settings);
            let want8 = want.to_srgb8();
            assert!(want.hits() > 150, "{name}: {} hits", want.hits());
            for &parts in parts {
                let (got, shared) = bricks_frame(&set, parts, cam, settings, true);
                let worst = got
                    .to_srgb8()
                    .iter()
                    .zip(&want8)
                    .map(|(a, b)| a.abs_diff(*b))
                    .max();
                eprintln!("{name}, {parts} bricks: worst {worst:?}, {shared} shared pixels");
                assert!(
                    worst <= Some(1),
                    "{name}, {parts} bricks: {worst:?}/255 off"
                );
                assert!(
                    shared * 20 > want.hits(),
                    "{name}: {shared} pixels span bricks"
                );
                if name == "fit" {
                    let (short, _) = bricks_frame(&set, parts, cam, settings, false);
                    let off = short
                        .to_srgb8()
                        .iter()
                        .zip(&want8)
                        .filter(|(a, b)| a.abs_diff(**b) > 1)
                        .count();
                    assert!(
                        off > 20,
                        "{parts} bricks without the reach: {off} values off"
                    );
                }
            }
        }
    }

    /// The support check refuses what data mode cannot render, with the reason, and accepts
    /// scivis through transparent tubes.
    #[test]
    fn refuses_what_it_cannot_render() {
        let ok = RenderSettings::default();
        assert_eq!(data_mode_support(&ok), Ok(()));
        let scivis = RenderSettings {
            renderer: RendererKind::Scivis,
            ..RenderSettings::default()
        };
        assert_eq!(data_mode_support(&scivis), Ok(()));
        let glassy_scivis = RenderSettings {
            opacity: 0.5,
            ..scivis.clone()
        };
        assert_eq!(data_mode_support(&glassy_scivis), Ok(()));
        let path = RenderSettings {
            renderer: RendererKind::PathTracer,
            ..RenderSettings::default()
        };
        assert!(data_mode_support(&path).unwrap_err().contains("bounces"));
        let spp = RenderSettings { spp: 4, ..scivis };
        assert!(data_mode_support(&spp).unwrap_err().contains("--spp 1"));
        let set = gtubes_gen::demo_neuron(1);
        assert!(!set_is_transparent(&set));
        let n = set.len();
        let glassy = set.clone().with_opacity(vec![0.3; n]).unwrap();
        assert!(set_is_transparent(&glassy));
    }
}
