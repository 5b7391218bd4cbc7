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
    percentile_window, Interp, Medium, MediumOptions, Slice, SliceColor, SliceOpacity, SlicePlane,
    TransferFunction,
};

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
/// marched.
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
