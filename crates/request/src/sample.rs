//! Volumes sampled onto tubes (`--sample FILE[:INDEX][:NAME]`, scene-file key `sample`), as
//! MRtrix `tcksample` does: every control point gets the volume's value at its centre as a
//! per-point attribute called NAME, which `--color-by`, `--radius-by`, `--opacity-by` and
//! `--emission-by` then use like any attribute the file carried, and `gtubes convert` writes
//! (VTK point data, TRX `dpv`).
//!
//! The value is trilinear in the volume's index space, clamped to the edge voxels inside the
//! volume's box (`[−½, n − ½]` per axis: the union of the voxels), which is what `tcksample`
//! gives. A point outside the box gets what [`Outside`] says: NaN by default (NaN values are
//! left out of the attribute's range; the colour, radius and opacity rules treat them as the
//! low end), the nearest edge voxel's value, or a constant.
//!
//! The points are sampled in the data file's own frame (RAS+ mm for .trk, .tck, TRX and the
//! volume readers), before a scene file's `translate`/`rotate`/`scale` moves them.

use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_volume::Volume;

use crate::{Report, RequestError, StyleSpec};

/// What a point outside the volume's box gets.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Outside {
    /// NaN (the default): "no value".
    #[default]
    Nan,
    /// The value at the nearest point of the box (the edge voxels extended outwards).
    Nearest,
    /// This constant.
    Value(f32),
}

impl Outside {
    /// Parses `nan`, `nearest` or a finite number.
    pub fn parse(s: &str) -> Result<Outside, String> {
        match s.trim() {
            "nan" => Ok(Outside::Nan),
            "nearest" => Ok(Outside::Nearest),
            t => match t.parse::<f32>() {
                Ok(v) if v.is_finite() => Ok(Outside::Value(v)),
                _ => Err(format!(
                    "`{s}`: expected `nan`, `nearest` or a finite number for points outside the volume"
                )),
            },
        }
    }
}

/// One volume to sample onto the tubes of a data file.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleSpec {
    /// The volume file (already resolved against a scene file's directory).
    pub file: String,
    /// The volume of a 4-D file (`None`: the first).
    pub index: Option<usize>,
    /// The attribute's name.
    pub name: String,
    /// What points outside the volume get.
    pub outside: Outside,
}

impl SampleSpec {
    /// Parses `FILE[:INDEX][:NAME]`. NAME is letters, digits, `_` and `-` (not only digits);
    /// without it the attribute is named after the file (`fa.nii.gz` → `fa`, `dwi.mif:3` →
    /// `dwi_3`).
    pub fn parse(spec: &str) -> Result<SampleSpec, String> {
        let is_name = |s: &str| {
            !s.is_empty()
                && s.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
                && !s.bytes().all(|b| b.is_ascii_digit())
        };
        let (rest, name) = match spec.rsplit_once(':') {
            Some((rest, tail)) if !rest.is_empty() && is_name(tail) => (rest, Some(tail)),
            _ => (spec, None),
        };
        let (file, index) = gtubes_formats::split_volume_spec(rest);
        if file.is_empty() {
            return Err(format!("`{spec}`: no volume file"));
        }
        let name = match name {
            Some(n) => n.to_string(),
            None => default_name(file, index),
        };
        Ok(SampleSpec {
            file: file.to_string(),
            index,
            name,
            outside: Outside::Nan,
        })
    }
}

/// The scene file's `sample` value: one spec or a list of them.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleList(pub Vec<String>);

impl<'de> serde::Deserialize<'de> for SampleList {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum OneOrMany {
            One(String),
            Many(Vec<String>),
        }
        match OneOrMany::deserialize(d) {
            Ok(OneOrMany::One(s)) => Ok(SampleList(vec![s])),
            Ok(OneOrMany::Many(v)) => Ok(SampleList(v)),
            Err(_) => Err(serde::de::Error::custom(
                "expected \"FILE[:INDEX][:NAME]\" or a list of them",
            )),
        }
    }
}

/// The `sample` and `sample_outside` keys of one `[[data]]` table, paths resolved against the
/// scene file's directory `dir`; an error carries the span of the offending value.
pub(crate) fn from_scene(
    sample: Option<&toml::Spanned<SampleList>>,
    sample_outside: Option<&toml::Spanned<toml::Value>>,
    dir: &std::path::Path,
) -> Result<Vec<SampleSpec>, (std::ops::Range<usize>, String)> {
    let outside = match sample_outside {
        None => Outside::Nan,
        Some(v) => {
            let text = match v.get_ref() {
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(f) => f.to_string(),
                other => other.to_string(),
            };
            Outside::parse(&text).map_err(|m| (v.span(), m))?
        }
    };
    let Some(list) = sample else {
        return Ok(Vec::new());
    };
    let mut out: Vec<SampleSpec> = Vec::new();
    for s in &list.get_ref().0 {
        let mut spec = SampleSpec::parse(s).map_err(|m| (list.span(), m))?;
        let p = dir.join(&spec.file);
        if !p.is_file() {
            return Err((
                list.span(),
                format!("volume file `{}` not found", p.display()),
            ));
        }
        spec.file = p.to_string_lossy().into_owned();
        spec.outside = outside;
        if out.iter().any(|o| o.name == spec.name) {
            return Err((
                list.span(),
                format!("two samples are named `{}`", spec.name),
            ));
        }
        out.push(spec);
    }
    Ok(out)
}

/// The file name without its directory and volume extensions, plus `_INDEX` when given.
fn default_name(file: &str, index: Option<usize>) -> String {
    let base = std::path::Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |f| f.to_string_lossy().into_owned());
    let mut stem = base.as_str();
    for ext in [".gz", ".nii", ".mif", ".mih", ".vtk"] {
        if stem.len() > ext.len() && stem.to_ascii_lowercase().ends_with(ext) {
            stem = &stem[..stem.len() - ext.len()];
        }
    }
    match index {
        Some(i) => format!("{stem}_{i}"),
        None => stem.to_string(),
    }
}

/// Loads a data file (or the demo) and adds the attributes its style's `sample` list asks for.
pub fn load_sampled(
    input: &str,
    style: &StyleSpec,
    report: &impl Report,
) -> Result<Loaded, RequestError> {
    let mut loaded = crate::load_raw(input, report)?;
    add_samples(&mut loaded, &style.sample, report)?;
    Ok(loaded)
}

/// Samples each volume at every point of `loaded` and appends the values as per-point
/// attributes. A name the file already uses is an error, and so is a volume that no point
/// lies in (almost always a tractogram and an image in different frames).
pub fn add_samples(
    loaded: &mut Loaded,
    specs: &[SampleSpec],
    report: &impl Report,
) -> Result<(), RequestError> {
    for s in specs {
        if loaded.attribute(&s.name).is_some() {
            return Err(RequestError::Invalid(format!(
                "--sample {}: the data already have an attribute `{}`; name the sample \
                 (--sample {}:NAME)",
                s.file, s.name, s.file
            )));
        }
        let stage = report.stage(format!("loading volume {}", s.file));
        let vol = gtubes_formats::load_volume(std::path::Path::new(&s.file), s.index)?;
        drop(stage);
        for w in &vol.warnings {
            report.warning(w);
        }
        let (values, outside) = sample_points(&vol.volume, loaded, s.outside);
        let n = values.len();
        if n > 0 && outside == n {
            return Err(RequestError::Invalid(format!(
                "--sample {}: none of the {n} points lies inside the volume's box; the tubes \
                 and the volume are not in the same frame (both are read as RAS+ mm)",
                s.file
            )));
        }
        if outside > 0 {
            let what = match s.outside {
                Outside::Nan => "NaN".to_string(),
                Outside::Nearest => "the nearest edge value".to_string(),
                Outside::Value(v) => v.to_string(),
            };
            report.note(&format!(
                "--sample {}: {outside} of {n} points lie outside the volume and get {what}",
                s.file
            ));
        }
        loaded.attributes.push(Attribute {
            name: s.name.clone(),
            per: Per::Point,
            components: 1,
            values,
        });
    }
    Ok(())
}

/// The volume's value at every point centre, and how many points were outside its box.
pub fn sample_points(vol: &Volume, loaded: &Loaded, policy: Outside) -> (Vec<f32>, usize) {
    let d = vol.dims();
    let mut outside = 0;
    let values = loaded
        .tubes
        .points()
        .iter()
        .map(|p| {
            let idx = vol.index_of(p.center);
            match vol.sample_trilinear(idx) {
                Some(v) => v as f32,
                None => {
                    outside += 1;
                    match policy {
                        Outside::Nan => f32::NAN,
                        Outside::Value(v) => v,
                        Outside::Nearest => {
                            let c = [0, 1, 2].map(|a| {
                                let x = idx[a];
                                if x.is_nan() {
                                    0.0
                                } else {
                                    x.clamp(-0.5, d[a] as f64 - 0.5)
                                }
                            });
                            vol.sample_trilinear(c).map_or(f32::NAN, |v| v as f32)
                        }
                    }
                }
            }
        })
        .collect();
    (values, outside)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_with_index_and_name() {
        let s = SampleSpec::parse("data/fa.nii.gz").unwrap();
        assert_eq!(
            (s.file.as_str(), s.index, s.name.as_str()),
            ("data/fa.nii.gz", None, "fa")
        );
        let s = SampleSpec::parse("dwi.mif:3").unwrap();
        assert_eq!(
            (s.file.as_str(), s.index, s.name.as_str()),
            ("dwi.mif", Some(3), "dwi_3")
        );
        let s = SampleSpec::parse("dwi.mif:0:b0").unwrap();
        assert_eq!(
            (s.file.as_str(), s.index, s.name.as_str()),
            ("dwi.mif", Some(0), "b0")
        );
        let s = SampleSpec::parse("t1.nii:T1-w").unwrap();
        assert_eq!(
            (s.file.as_str(), s.index, s.name.as_str()),
            ("t1.nii", None, "T1-w")
        );
        assert!(SampleSpec::parse(":fa").unwrap().file == ":fa");
        assert_eq!(Outside::parse("nearest"), Ok(Outside::Nearest));
        assert_eq!(Outside::parse("-1.5"), Ok(Outside::Value(-1.5)));
        assert!(Outside::parse("inf").is_err());
    }

    #[test]
    fn points_inside_interpolate_and_outside_follow_the_policy() {
        use gtubes_math::{Sphere, Vec3};
        use gtubes_volume::{Affine, Voxels};
        // value = 10 x along a 3-voxel row at x = 0, 1, 2 mm (box -0.5 .. 2.5).
        let vol = Volume::new(
            [3, 1, 1],
            Voxels::U8(vec![0, 10, 20]),
            Affine::IDENTITY,
            1.0,
            0.0,
        )
        .unwrap();
        let pts: Vec<Sphere> = [0.25f32, 1.5, 2.4, 3.0, -2.0]
            .iter()
            .map(|&x| Sphere::new(Vec3::new(x, 0.0, 0.0), 0.1))
            .collect();
        let set = gtubes_tubes::TubeSet::new(pts, &[-1, 0, 1, 2, 3]).unwrap();
        let l = Loaded::from_tubes(set);
        let (v, out) = sample_points(&vol, &l, Outside::Nan);
        assert_eq!(out, 2);
        assert_eq!(&v[..3], &[2.5, 15.0, 20.0]);
        assert!(v[3].is_nan() && v[4].is_nan());
        let (v, _) = sample_points(&vol, &l, Outside::Nearest);
        assert_eq!(&v[3..], &[20.0, 0.0]);
        let (v, _) = sample_points(&vol, &l, Outside::Value(-1.0));
        assert_eq!(&v[3..], &[-1.0, -1.0]);
    }
}
