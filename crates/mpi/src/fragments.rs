//! Data-parallel rendering: each rank ray-casts its brick ([`Clipped`](crate::Clipped)); the
//! pixels it hit go to rank 0 as fragments (pixel index, depth, colour, normal, albedo: sparse,
//! as IceT's active pixels), and rank 0 keeps the nearest per pixel (sort-last, opaque).

#[cfg(feature = "mpi")]
use gtubes_render::{Buffers, Camera, Traceable};
use gtubes_render::{Frame, RenderSettings, RendererKind, Transparency};
use gtubes_tubes::TubeSet;
#[cfg(feature = "mpi")]
use std::time::Instant;

use crate::MpiError;
#[cfg(feature = "mpi")]
use crate::{Cluster, FrameStats};

/// Words per fragment: pixel index, depth, rgb, normal, albedo.
const WORDS: usize = 11;

/// `Ok` when `settings` render `set` exactly in data-parallel mode, else why not. Exact is
/// opaque ray casting of one sample per pixel: a hit then depends on the primary ray and the
/// hit link only, which a brick that holds the hit has. Refused, with the reason:
/// * scivis and the path tracer: their shadow, AO and bounce rays leave the brick and would
///   miss the links of other bricks (ghosts are only the links that cross a face; no ray is
///   forwarded between ranks), so shadows and occlusion would be lost at brick faces;
/// * transparency (tubes with opacity, `--opacity` below 1, `--transparency exact|csg`): the
///   surfaces of several bricks would have to be blended in depth order, which this
///   compositor does not do;
/// * more than one sample per pixel, or a time limit: the mean of nearest hits is not the
///   nearest of means; each sample would have to be composited on its own.
pub fn data_mode_support(settings: &RenderSettings, set: &TubeSet) -> Result<(), String> {
    let mode = "--mpi-mode data";
    match settings.renderer {
        RendererKind::Raycast => {}
        RendererKind::Scivis => {
            return Err(format!(
                "{mode} renders with the ray caster only: scivis's shadow and ambient-occlusion \
                 rays leave a rank's brick and would miss the links of the other bricks \
                 (use --mpi-mode image, or --renderer raycast)"
            ))
        }
        RendererKind::PathTracer => {
            return Err(format!(
                "{mode} renders with the ray caster only: path-traced bounces leave a rank's \
                 brick and would miss the links of the other bricks (use --mpi-mode image)"
            ))
        }
    }
    if settings.spp != 1 || settings.time_limit.is_some() {
        return Err(format!(
            "{mode} composites one sample per pixel: give --spp 1 and no --time-limit (or use \
             --mpi-mode image)"
        ));
    }
    let set_transparent = set
        .opacity()
        .iter()
        .any(|&a| (a * 65535.0).round() < 65535.0);
    let transparent = match settings.transparency {
        Transparency::Off => false,
        Transparency::Auto => set_transparent || settings.opacity < 1.0,
        Transparency::Exact | Transparency::Csg => true,
    };
    if transparent {
        return Err(format!(
            "{mode} composites opaque hits only, and these tubes are rendered transparent \
             (opacity below 1, or --transparency exact/csg): use --mpi-mode image, or \
             --transparency off"
        ));
    }
    Ok(())
}

/// This rank's hit pixels of `frame`.
pub fn pack_fragments(frame: &Frame) -> Vec<u8> {
    let mut out = Vec::new();
    for (p, &d) in frame.depth.iter().enumerate() {
        if !d.is_finite() {
            continue;
        }
        out.extend_from_slice(&(p as u32).to_le_bytes());
        let words = std::iter::once(d)
            .chain(frame.rgb[3 * p..3 * p + 3].iter().copied())
            .chain(frame.normal[3 * p..3 * p + 3].iter().copied())
            .chain(frame.albedo[3 * p..3 * p + 3].iter().copied());
        for v in words {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Keeps, per pixel, the fragment of `bytes` (from `rank`) nearer than what `frame` has:
/// strictly nearer, so equal depths stay with the lower rank.
pub fn merge_fragments(frame: &mut Frame, rank: usize, bytes: &[u8]) -> Result<(), MpiError> {
    let garbled = || MpiError::Garbled {
        rank,
        bytes: bytes.len(),
    };
    if !bytes.len().is_multiple_of(WORDS * 4) {
        return Err(garbled());
    }
    let n = frame.depth.len();
    for f in bytes.chunks_exact(WORDS * 4) {
        let w = |k: usize| -> [u8; 4] { f[4 * k..4 * k + 4].try_into().expect("4 bytes") };
        let p = u32::from_le_bytes(w(0)) as usize;
        if p >= n {
            return Err(garbled());
        }
        let v = |k: usize| f32::from_le_bytes(w(k));
        let d = v(1);
        if d < frame.depth[p] {
            frame.depth[p] = d;
            for k in 0..3 {
                frame.rgb[3 * p + k] = v(2 + k);
                frame.normal[3 * p + k] = v(5 + k);
                frame.albedo[3 * p + k] = v(8 + k);
            }
        }
    }
    Ok(())
}

#[cfg(feature = "mpi")]
/// Renders this rank's brick (`scene`: the rank's [`Clipped`](crate::Clipped) primitives) and
/// composites the ranks' fragments at rank 0: `Some(frame)` there, equal bit for bit to the
/// single-process ray-cast image when [`data_mode_support`] accepted the settings; `None`
/// elsewhere. Collective.
pub fn render_data<'b, S: Traceable>(
    cluster: &Cluster,
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
) -> Result<(Option<&'b Frame>, FrameStats), MpiError> {
    let t0 = Instant::now();
    let frame = gtubes_render::render_into(scene, cam, settings, buffers, |_, _| {});
    let render_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mine = if cluster.is_root() {
        Vec::new()
    } else {
        pack_fragments(frame)
    };
    crate::gather_frame(cluster, buffers, mine, render_s, t1, merge_fragments)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fragments merge by depth, ties to the earlier rank, misses untouched.
    #[test]
    fn nearest_fragment_wins() {
        let mut a = Frame::new(3, 1);
        a.depth = vec![2.0, f32::INFINITY, 5.0];
        a.rgb = vec![0.1; 9];
        let mut b = Frame::new(3, 1);
        b.depth = vec![1.0, f32::INFINITY, 5.0];
        b.rgb = vec![0.7; 9];
        b.normal = vec![1.0; 9];
        merge_fragments(&mut a, 1, &pack_fragments(&b)).unwrap();
        assert_eq!(a.depth, vec![1.0, f32::INFINITY, 5.0]);
        assert_eq!(&a.rgb[0..3], &[0.7; 3]);
        assert_eq!(&a.rgb[3..9], &[0.1; 6]);
        assert_eq!(&a.normal[6..9], &[0.0; 3]);
        assert!(merge_fragments(&mut a, 2, &[0; 7]).is_err());
        let far = [[9u8, 0, 0, 0], 1f32.to_le_bytes()].concat();
        let bad: Vec<u8> = far.iter().copied().chain([0; 36]).collect();
        assert!(matches!(
            merge_fragments(&mut a, 2, &bad),
            Err(MpiError::Garbled { rank: 2, .. })
        ));
    }

    /// The support check refuses what data mode would render wrong, with the reason.
    #[test]
    fn refuses_what_it_cannot_render_exactly() {
        let set = gtubes_gen::demo_neuron(1);
        let ok = RenderSettings::default();
        assert_eq!(data_mode_support(&ok, &set), Ok(()));
        let scivis = RenderSettings {
            renderer: RendererKind::Scivis,
            ..RenderSettings::default()
        };
        assert!(data_mode_support(&scivis, &set)
            .unwrap_err()
            .contains("shadow"));
        let spp = RenderSettings {
            spp: 4,
            ..RenderSettings::default()
        };
        assert!(data_mode_support(&spp, &set)
            .unwrap_err()
            .contains("--spp 1"));
        let faint = RenderSettings {
            opacity: 0.5,
            ..RenderSettings::default()
        };
        assert!(data_mode_support(&faint, &set)
            .unwrap_err()
            .contains("transparent"));
        let n = set.len();
        let glassy = set.clone().with_opacity(vec![0.3; n]).unwrap();
        assert!(data_mode_support(&ok, &glassy).is_err());
        let off = RenderSettings {
            transparency: Transparency::Off,
            ..RenderSettings::default()
        };
        assert_eq!(data_mode_support(&off, &glassy), Ok(()));
    }
}
