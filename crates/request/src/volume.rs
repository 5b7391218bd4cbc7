//! The volume beside the tubes and its slices, as a request gives them (`--volume FILE[:index]`,
//! `--volume-tf`, `--volume-range`, `--volume-colormap`, `--volume-unit`, `--volume-step`,
//! `--volume-nearest`, `--volume-shading`, `--slice SPEC`), and the one path from them to what
//! the renderers take: a [`Medium`] and its [`Slice`]s, which `gtubes_scene::WithVolume` adds
//! to any scene.
//!
//! # `--volume-tf`
//!
//! The opacity transfer function, `X:A,...` in the syntax of `--opacity-tf` (X the value scaled
//! from the window `--volume-range`, default the 2nd–98th percentile, to `[0, 1]`), where `A` is
//! the opacity of a slab `--volume-unit` thick (default 1 world unit, 1 mm for brain images):
//! the image does not change with the sampling step or the voxel size. `off` draws no volume
//! (the slices stay). The colours come from `--volume-colormap` over the same window.
//!
//! # `--slice SPEC[:OPTION...]`
//!
//! * `i=40`, `j=0.5`, `k=12` (also `x`, `y`, `z` for the voxel axes i, j, k): the plane of voxel
//!   index 40 along i; a number with a decimal point is a fraction of the way from the first
//!   voxel centre (0.0) to the last (1.0);
//! * `x=12.5mm` (also `y`, `z`): the world plane x = 12.5 mm (RAS+);
//! * `plane:X,Y,Z:NX,NY,NZ`: the oblique plane through (X, Y, Z) with normal (NX, NY, NZ);
//! * options: `opacity=A` (in `[0, 1]`, default 1: the slice hides what lies behind it; below 1
//!   what lies behind shows through) or `opacity=tf` (the transfer function's `A` at the
//!   value); `color=gray` (default: a grey ramp over the window) or `color=tf` (the colour map).

use std::sync::Arc;

use gtubes_volume::{
    percentile_window, Interp, Medium, MediumOptions, Slice, SliceColor, SliceError, SliceOpacity,
    SlicePlane, TransferFunction, Volume,
};

use gtubes_math::{Aabb, Vec3};

use crate::{Report, RequestError};

/// The default opacity transfer function: clear below 30% of the window, then rising to an
/// opacity of 0.05 per unit at its top.
pub const DEFAULT_TF: &str = "0:0,0.3:0,1:0.05";

/// The default colour map of the volume.
pub const DEFAULT_COLORMAP: &str = "greys_r";

/// One slice as typed (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct SliceSpec {
    /// Where it lies.
    pub plane: SlicePlane,
    /// Colour rule.
    pub color: SliceColor,
    /// Opacity rule.
    pub opacity: SliceOpacity,
    /// The text it was parsed from (messages).
    pub text: String,
}

/// The volume of a request and how it is shown.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeRequest {
    /// The volume file.
    pub file: String,
    /// The volume of a 4-D file (`None`: the first).
    pub index: Option<usize>,
    /// Opacity transfer function (`X:A,...`, valid); `None`: the volume is not drawn.
    pub tf: Option<String>,
    /// Values at 0 and 1 of the transfer function; `None`: the 2nd–98th percentile.
    pub range: Option<[f64; 2]>,
    /// Colour map of the volume (and of `color=tf` slices).
    pub colormap: String,
    /// Thickness whose opacity `tf` gives (> 0, world units).
    pub unit: f64,
    /// March step as a fraction of the smallest voxel size (> 0).
    pub step: f32,
    /// Nearest instead of trilinear sampling.
    pub nearest: bool,
    /// Gradient shading of the volume.
    pub shading: bool,
    /// The slices, in order.
    pub slices: Vec<SliceSpec>,
}

impl VolumeRequest {
    /// `file` with the defaults: the default transfer function, no slices.
    pub fn new(file: &str, index: Option<usize>) -> VolumeRequest {
        VolumeRequest {
            file: file.to_string(),
            index,
            tf: Some(DEFAULT_TF.into()),
            range: None,
            colormap: DEFAULT_COLORMAP.into(),
            unit: 1.0,
            step: 1.0,
            nearest: false,
            shading: false,
            slices: Vec::new(),
        }
    }
}

/// Volume values typed on a front end; each replaces the request's (module docs).
#[derive(Clone, Debug, Default, PartialEq)]
#[allow(missing_docs)]
pub struct VolumeOverrides {
    /// `FILE[:index]`, split.
    pub file: Option<(String, Option<usize>)>,
    /// `Some(None)`: `--volume-tf off`.
    pub tf: Option<Option<String>>,
    pub range: Option<[f64; 2]>,
    pub colormap: Option<String>,
    pub unit: Option<f64>,
    pub step: Option<f32>,
    pub nearest: Option<bool>,
    pub shading: Option<bool>,
    pub slices: Option<Vec<SliceSpec>>,
}

impl VolumeOverrides {
    /// Applies the typed values to `v` (creating it when a file is typed); fails when a volume
    /// option or a slice is typed with no volume to apply it to.
    pub fn apply(&self, v: &mut Option<VolumeRequest>) -> Result<(), RequestError> {
        if let Some((file, index)) = &self.file {
            match v {
                Some(v) => {
                    v.file = file.clone();
                    v.index = *index;
                }
                None => *v = Some(VolumeRequest::new(file, *index)),
            }
        }
        let Some(v) = v else {
            let typed = self.tf.is_some()
                || self.range.is_some()
                || self.colormap.is_some()
                || self.unit.is_some()
                || self.step.is_some()
                || self.nearest.is_some()
                || self.shading.is_some()
                || self.slices.as_ref().is_some_and(|s| !s.is_empty());
            if typed {
                return Err(RequestError::Invalid(
                    "--slice and the --volume-* options need a volume: add --volume FILE".into(),
                ));
            }
            return Ok(());
        };
        if let Some(tf) = &self.tf {
            v.tf = tf.clone();
        }
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = &self.$f { v.$f = x.clone(); } )* };
        }
        set!(colormap, unit, step, nearest, shading, slices);
        if self.range.is_some() {
            v.range = self.range;
        }
        Ok(())
    }
}

/// `off` or a transfer function in the `--opacity-tf` syntax.
pub fn parse_volume_tf(s: &str) -> Result<Option<String>, String> {
    if s.trim().eq_ignore_ascii_case("off") {
        return Ok(None);
    }
    crate::value::parse_opacity_tf(s).map(Some)
}

/// `MIN,MAX` with MIN < MAX, both finite (`--volume-range`).
pub fn parse_volume_range(s: &str) -> Result<[f64; 2], String> {
    crate::value::parse_min_max(s, |v| v.parse::<f64>().ok().filter(|x| x.is_finite()))
}

/// One `--slice` (module docs).
pub fn parse_slice(s: &str) -> Result<SliceSpec, String> {
    let bad = |why: &str| {
        format!(
            "`{s}`: {why} (expected i=INDEX, j=FRACTION like 0.5, x=MMmm, or \
             plane:X,Y,Z:NX,NY,NZ, then :opacity=A|tf and :color=gray|tf)"
        )
    };
    let mut parts = s.split(':');
    let head = parts.next().unwrap_or("").trim();
    let plane = if head.eq_ignore_ascii_case("plane") {
        let point = crate::value::parse_vec3(parts.next().unwrap_or(""))
            .map_err(|e| bad(&format!("point: {e}")))?;
        let normal = crate::value::parse_vec3(parts.next().unwrap_or(""))
            .map_err(|e| bad(&format!("normal: {e}")))?;
        if normal.iter().all(|&c| c == 0.0) {
            return Err(bad("the normal is zero"));
        }
        SlicePlane::Oblique { point, normal }
    } else {
        let (axis, value) = head.split_once('=').ok_or_else(|| bad("no `=`"))?;
        let axis = match axis.trim().to_ascii_lowercase().as_str() {
            "i" | "x" => 0,
            "j" | "y" => 1,
            "k" | "z" => 2,
            other => return Err(bad(&format!("unknown axis `{other}`"))),
        };
        let value = value.trim();
        let num = |t: &str| match t.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(bad(&format!("`{t}` is not a finite number"))),
        };
        if let Some(mm) = value.strip_suffix("mm") {
            SlicePlane::World { axis, mm: num(mm)? }
        } else if value.contains('.') {
            let fraction = num(value)?;
            if !(0.0..=1.0).contains(&fraction) {
                return Err(bad("a fraction (a number with a point) must lie in [0, 1]"));
            }
            SlicePlane::Fraction { axis, fraction }
        } else {
            let index = value
                .parse::<u32>()
                .map_err(|_| bad(&format!("`{value}` is not a voxel index")))?;
            SlicePlane::Index {
                axis,
                index: index as f64,
            }
        }
    };
    let (mut color, mut opacity) = (SliceColor::Window, SliceOpacity::default());
    for opt in parts {
        let (k, v) = opt
            .split_once('=')
            .ok_or_else(|| bad(&format!("option `{opt}` is not KEY=VALUE")))?;
        match (k.trim(), v.trim()) {
            ("opacity", "tf") => opacity = SliceOpacity::Tf,
            ("opacity", a) => match a.parse::<f32>() {
                Ok(a) if (0.0..=1.0).contains(&a) => opacity = SliceOpacity::Constant(a),
                _ => return Err(bad(&format!("opacity `{a}` is not in [0, 1] nor `tf`"))),
            },
            ("color" | "colour", "gray" | "grey" | "window") => color = SliceColor::Window,
            ("color" | "colour", "tf") => color = SliceColor::Tf,
            _ => return Err(bad(&format!("unknown option `{opt}`"))),
        }
    }
    Ok(SliceSpec {
        plane,
        color,
        opacity,
        text: s.to_string(),
    })
}

/// What [`VolumeRequest::load`] gives: the medium and the slices, and whether the volume is
/// marched. Cheap to clone (the voxels are shared).
#[derive(Clone, Debug)]
pub struct LoadedVolumeScene {
    /// The volume through its transfer function.
    pub medium: Medium,
    /// March it (false for `--volume-tf off`).
    pub show: bool,
    /// The slices, placed.
    pub slices: Vec<Slice>,
}

impl VolumeRequest {
    /// Loads the file and builds the transfer function, the min/max grid and the slices.
    pub fn load(&self, report: &impl Report) -> Result<LoadedVolumeScene, RequestError> {
        let path = std::path::Path::new(&self.file);
        let _stage = report.stage(format!("loading volume {}", self.file));
        let loaded = gtubes_formats::load_volume(path, self.index)?;
        for w in &loaded.warnings {
            report.warning(w);
        }
        let volume = Arc::new(loaded.volume);
        let window = match self.range {
            Some([a, b]) => (a, b),
            None => percentile_window(&volume, 0.02, 0.98).ok_or_else(|| {
                RequestError::Invalid(format!(
                    "{}: the volume has no finite value (give --volume-range)",
                    self.file
                ))
            })?,
        };
        if self.range.is_none() {
            report.note(&format!(
                "volume {}: window {:.6}..{:.6} (the 2nd-98th percentile; set --volume-range)",
                self.file, window.0, window.1
            ));
        }
        let cmap = gtubes_render::Colormap::by_name(&self.colormap).ok_or_else(|| {
            RequestError::Invalid(format!(
                "--volume-colormap: unknown map `{}` (use {})",
                self.colormap,
                gtubes_render::COLORMAPS.join(", ")
            ))
        })?;
        let opacity = match &self.tf {
            Some(t) => Some(gtubes_style::TransferFunction::parse(t)?),
            None => None,
        };
        let tf = TransferFunction::new(
            window,
            self.unit,
            |x| cmap.eval(x),
            |x| opacity.as_ref().map_or(0.0, |o| o.eval(x)),
        )
        .map_err(|e| RequestError::Invalid(format!("{}: {e}", self.file)))?;
        if !(self.step > 0.0 && self.step.is_finite()) {
            return Err(RequestError::Invalid(format!(
                "--volume-step {} is not a positive number",
                self.step
            )));
        }
        let opts = MediumOptions {
            step: self.step,
            interp: if self.nearest {
                Interp::Nearest
            } else {
                Interp::Trilinear
            },
            shading: self.shading,
            ..MediumOptions::default()
        };
        let mut slices = Vec::new();
        for s in &self.slices {
            let slice = Slice::new(s.plane, s.color, s.opacity, &volume).map_err(|e| {
                RequestError::Invalid(format!("--slice {}: {} ({e})", s.text, self.file))
            })?;
            slices.push(slice);
        }
        if slices.len() > gtubes_scene::SLICE_SLOTS {
            return Err(RequestError::Invalid(format!(
                "{} slices given; at most {} are drawn",
                slices.len(),
                gtubes_scene::SLICE_SLOTS
            )));
        }
        Ok(LoadedVolumeScene {
            medium: Medium::new(volume, tf, opts),
            show: self.tf.is_some(),
            slices,
        })
    }
}

impl LoadedVolumeScene {
    /// `scene` with this volume and its slices, as every front end draws it; the slices'
    /// material (emissive of strength 1, the id after the scene's: scivis and the path tracer
    /// show the slice's colour unlit, the data's grey levels whatever the lights) is added to
    /// `settings`. `secondary`: an owned copy of the scene's secondary-ray view when it is not
    /// the scene itself (`gtubes_world::World::secondary_twin`), so that `--clip-shadows whole`
    /// still holds under the volume.
    pub fn around<S: gtubes_scene::Traceable>(
        self,
        scene: S,
        secondary: Option<S>,
        settings: &mut gtubes_render::RenderSettings,
    ) -> gtubes_scene::WithVolume<S> {
        if !self.slices.is_empty() && settings.materials.len() == scene.material_count() as usize {
            settings
                .materials
                .push(gtubes_render::Material::Emissive { strength: 1.0 });
        }
        let w = gtubes_scene::WithVolume::new(scene, self.medium, self.show, self.slices)
            .expect("load checked the slice count");
        match secondary {
            Some(s) => w.with_secondary(s),
            None => w,
        }
    }

    /// What the fitted camera frames of the volume: its box when the volume is drawn, the
    /// slices' pieces of the box with slices only (the polygon where each plane crosses the
    /// box), nothing otherwise. The box and the outline points (radius 0) the tight fit takes.
    pub fn fit_extent(&self) -> (Aabb, Vec<([f64; 3], f64)>) {
        let points: Vec<Vec3> = if self.show {
            box_corners(&self.medium).to_vec()
        } else {
            self.slices
                .iter()
                .flat_map(|s| slice_outline(s, &self.medium))
                .collect()
        };
        let b = points
            .iter()
            .fold(Aabb::EMPTY, |b, &p| b.union(&Aabb::new(p, p)));
        let outline = points
            .iter()
            .map(|p| ([p.x as f64, p.y as f64, p.z as f64], 0.0))
            .collect();
        (b, outline)
    }
}

/// `slice` moved along its normal by `voxels` voxels: an index plane (or a fraction, which
/// becomes an index) by `voxels` indices, a world or oblique plane by `voxels` times the
/// smallest voxel size. The colour and opacity rules are kept. Fails, naming the plane, when
/// the moved plane leaves the volume.
pub fn moved_slice(slice: &Slice, volume: &Volume, voxels: f64) -> Result<Slice, SliceError> {
    let dims = volume.dims();
    let vs = volume.voxel_size();
    let step = vs[0].min(vs[1]).min(vs[2]) * voxels;
    let plane = match slice.plane() {
        SlicePlane::Index { axis, index } => SlicePlane::Index {
            axis,
            index: index + voxels,
        },
        SlicePlane::Fraction { axis, fraction } => SlicePlane::Index {
            axis,
            index: fraction * (f64::from(dims[axis.min(2)]) - 1.0) + voxels,
        },
        SlicePlane::World { axis, mm } => SlicePlane::World {
            axis,
            mm: mm + step,
        },
        SlicePlane::Oblique { point, normal } => {
            let len = (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2])
                .sqrt()
                .max(f64::MIN_POSITIVE);
            SlicePlane::Oblique {
                point: [0, 1, 2].map(|k| point[k] + normal[k] / len * step),
                normal,
            }
        }
    };
    Slice::new(plane, slice.color, slice.opacity, volume)
}

/// A short name of where a slice lies: `k = 41`, `z = 12.5 mm`, `plane through 1, 2, 3`.
pub fn slice_label(plane: SlicePlane) -> String {
    let ijk = |a: usize| ["i", "j", "k"].get(a).copied().unwrap_or("?");
    let xyz = |a: usize| ["x", "y", "z"].get(a).copied().unwrap_or("?");
    match plane {
        SlicePlane::Index { axis, index } => format!("{} = {index}", ijk(axis)),
        SlicePlane::Fraction { axis, fraction } => format!("{} = {fraction} of the way", ijk(axis)),
        SlicePlane::World { axis, mm } => format!("{} = {mm} mm", xyz(axis)),
        SlicePlane::Oblique { point: p, .. } => {
            format!("plane through {:.3}, {:.3}, {:.3}", p[0], p[1], p[2])
        }
    }
}

/// The world corners of the volume's box (`[−½, n − ½]³` in index space), corner `c` at the
/// high end of axis `a` when bit `a` of `c` is set.
fn box_corners(m: &Medium) -> [Vec3; 8] {
    let v = m.volume();
    let dims = v.dims();
    std::array::from_fn(|c| {
        let q = [0, 1, 2].map(|a| {
            if c >> a & 1 == 1 {
                dims[a] as f64 - 0.5
            } else {
                -0.5
            }
        });
        let p = v.to_world().apply(q);
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
    })
}

/// The polygon where `slice`'s plane crosses the volume's box: the crossings of the box's 12
/// edges (corners on the plane included), in no particular order.
pub fn slice_outline(slice: &Slice, m: &Medium) -> Vec<Vec3> {
    let c = box_corners(m);
    let (n, off) = (slice.normal(), slice.offset());
    let d = c.map(|p| n.dot(p) - off);
    let mut out = Vec::new();
    for a in 0..8usize {
        if d[a] == 0.0 {
            out.push(c[a]);
        }
        for axis in 0..3 {
            let b = a | 1 << axis;
            if b != a && (d[a] < 0.0) != (d[b] < 0.0) && d[a] != 0.0 && d[b] != 0.0 {
                let s = d[a] / (d[a] - d[b]);
                out.push(c[a] + (c[b] - c[a]) * s);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_parse() {
        let s = parse_slice("z=40").unwrap();
        assert_eq!(
            s.plane,
            SlicePlane::Index {
                axis: 2,
                index: 40.0
            }
        );
        assert_eq!(
            (s.color, s.opacity),
            (SliceColor::Window, SliceOpacity::Constant(1.0))
        );
        let s = parse_slice("i=0.5:opacity=0.3:color=tf").unwrap();
        assert_eq!(
            s.plane,
            SlicePlane::Fraction {
                axis: 0,
                fraction: 0.5
            }
        );
        assert_eq!(
            (s.color, s.opacity),
            (SliceColor::Tf, SliceOpacity::Constant(0.3))
        );
        let s = parse_slice("y=-12.5mm:opacity=tf").unwrap();
        assert_eq!(s.plane, SlicePlane::World { axis: 1, mm: -12.5 });
        assert_eq!(s.opacity, SliceOpacity::Tf);
        let s = parse_slice("plane:1,2,3:0,0,1").unwrap();
        assert_eq!(
            s.plane,
            SlicePlane::Oblique {
                point: [1.0, 2.0, 3.0],
                normal: [0.0, 0.0, 1.0]
            }
        );
        for bad in [
            "",
            "z",
            "w=3",
            "z=1.5",
            "z=-3",
            "z=abc",
            "plane:1,2:0,0,1",
            "plane:0,0,0:0,0,0",
            "z=4:opacity=2",
            "z=4:color=red",
            "z=4:foo",
        ] {
            assert!(parse_slice(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_volume_tf("off").unwrap(), None);
        assert!(parse_volume_tf("0:0,1:0.1").unwrap().is_some());
        assert!(parse_volume_tf("0:2").is_err());
    }

    /// 10 × 20 × 30 voxels of 2 mm from (1, 2, 3): the box is [0, 20] × [1, 41] × [2, 62].
    fn loaded(show: bool, slices: &[SlicePlane]) -> LoadedVolumeScene {
        let a = gtubes_volume::Affine([
            [2.0, 0.0, 0.0, 1.0],
            [0.0, 2.0, 0.0, 2.0],
            [0.0, 0.0, 2.0, 3.0],
        ]);
        let v = Volume::new(
            [10, 20, 30],
            gtubes_volume::Voxels::U8(vec![7; 6000]),
            a,
            1.0,
            0.0,
        )
        .unwrap();
        let tf = TransferFunction::new((0.0, 10.0), 1.0, |_| [1.0; 3], |_| 0.1).unwrap();
        let slices = slices
            .iter()
            .map(|&p| Slice::new(p, SliceColor::Window, SliceOpacity::Constant(1.0), &v).unwrap())
            .collect();
        LoadedVolumeScene {
            medium: Medium::new(Arc::new(v), tf, MediumOptions::default()),
            show,
            slices,
        }
    }

    #[test]
    fn the_fit_frames_the_drawn_volume_or_its_slices() {
        let k = SlicePlane::Index {
            axis: 2,
            index: 4.0,
        };
        let (b, o) = loaded(true, &[k]).fit_extent();
        assert_eq!(
            (b.min, b.max),
            (Vec3::new(0.0, 1.0, 2.0), Vec3::new(20.0, 41.0, 62.0))
        );
        assert_eq!(o.len(), 8);
        // Slices only: the piece of the plane z = 3 + 2·4 = 11 inside the box.
        let (b, o) = loaded(false, &[k]).fit_extent();
        assert_eq!(
            (b.min, b.max),
            (Vec3::new(0.0, 1.0, 11.0), Vec3::new(20.0, 41.0, 11.0))
        );
        assert_eq!(o.len(), 4);
        // Two slices: the union of their pieces; an oblique one through the box centre.
        let i = SlicePlane::Fraction {
            axis: 0,
            fraction: 0.0,
        };
        let (b, _) = loaded(false, &[k, i]).fit_extent();
        assert_eq!(
            (b.min, b.max),
            (Vec3::new(0.0, 1.0, 2.0), Vec3::new(20.0, 41.0, 62.0))
        );
        let diag = SlicePlane::Oblique {
            point: [10.0, 21.0, 32.0],
            normal: [1.0, 1.0, 0.0],
        };
        let (b, o) = loaded(false, &[diag]).fit_extent();
        for p in &o {
            assert!((p.0[0] + p.0[1] - 31.0).abs() < 1e-4, "{p:?} off the plane");
        }
        assert_eq!((b.min.z, b.max.z), (2.0, 62.0));
        // Nothing drawn: nothing to frame.
        let (b, o) = loaded(false, &[]).fit_extent();
        assert!(b.is_empty() && o.is_empty());
    }

    #[test]
    fn slices_move_by_voxels_and_stop_at_the_volume() {
        let l = loaded(
            false,
            &[SlicePlane::Index {
                axis: 2,
                index: 4.0,
            }],
        );
        let vol = l.medium.volume();
        let s = l.slices[0];
        let up = moved_slice(&s, vol, 1.0).unwrap();
        assert_eq!(
            up.plane(),
            SlicePlane::Index {
                axis: 2,
                index: 5.0
            }
        );
        assert_eq!(up.offset(), s.offset() + 2.0);
        let ten = moved_slice(&s, vol, -4.0).unwrap();
        assert_eq!(slice_label(ten.plane()), "k = 0");
        let e = moved_slice(&s, vol, -10.0).unwrap_err();
        assert!(e.to_string().contains("outside the volume"), "{e}");
        // A fraction becomes an index; a world plane moves by the smallest voxel size.
        let f = Slice::new(
            SlicePlane::Fraction {
                axis: 0,
                fraction: 1.0,
            },
            SliceColor::Window,
            SliceOpacity::Tf,
            vol,
        )
        .unwrap();
        let f = moved_slice(&f, vol, -1.0).unwrap();
        assert_eq!(
            f.plane(),
            SlicePlane::Index {
                axis: 0,
                index: 8.0
            }
        );
        assert_eq!(f.opacity, SliceOpacity::Tf);
        let w = Slice::new(
            SlicePlane::World { axis: 1, mm: 40.0 },
            SliceColor::Window,
            SliceOpacity::Constant(1.0),
            vol,
        )
        .unwrap();
        assert_eq!(
            moved_slice(&w, vol, -1.0).unwrap().plane(),
            SlicePlane::World { axis: 1, mm: 38.0 }
        );
        assert!(
            moved_slice(&w, vol, 1.0).is_err(),
            "y = 42 mm misses the box"
        );
    }

    #[test]
    fn overrides_need_a_volume() {
        let mut v = None;
        let o = VolumeOverrides {
            slices: Some(vec![parse_slice("z=1").unwrap()]),
            ..Default::default()
        };
        assert!(o.apply(&mut v).is_err());
        let o = VolumeOverrides {
            file: Some(("a.nii".into(), Some(2))),
            tf: Some(None),
            ..o
        };
        o.apply(&mut v).unwrap();
        let v = v.unwrap();
        assert_eq!(
            (v.file.as_str(), v.index, v.tf, v.slices.len()),
            ("a.nii", Some(2), None, 1)
        );
    }
}
