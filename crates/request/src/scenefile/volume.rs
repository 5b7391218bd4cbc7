//! The scene file's `[volume]` table and `[[slice]]` tables (docs/scene-files.md): the same
//! values as the `--volume*` and `--slice` flags ([`crate::volume`]).

use serde::Deserialize;
use std::path::Path;
use toml::Spanned;

use super::schema::Positive;
use crate::volume::{parse_slice, parse_volume_tf, VolumeRequest};
use crate::RequestError;

/// `[volume]`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct VolumeToml {
    /// Path relative to the scene file.
    pub file: Spanned<String>,
    /// Volume of a 4-D file.
    pub index: Option<usize>,
    /// `X:A,...` or `off`.
    pub tf: Option<VolumeTf>,
    /// `[MIN, MAX]`.
    pub range: Option<VolumeRange>,
    pub colormap: Option<String>,
    pub unit: Option<Positive>,
    pub step: Option<Positive>,
    pub nearest: Option<bool>,
    pub shading: Option<bool>,
}

/// A checked `--volume-tf` value.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "String")]
pub struct VolumeTf(pub Option<String>);

impl TryFrom<String> for VolumeTf {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        parse_volume_tf(&s).map(VolumeTf)
    }
}

/// `[MIN, MAX]` with MIN < MAX, both finite.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "[f64; 2]")]
pub struct VolumeRange(pub [f64; 2]);

impl TryFrom<[f64; 2]> for VolumeRange {
    type Error = String;
    fn try_from([a, b]: [f64; 2]) -> Result<Self, String> {
        if a.is_finite() && b.is_finite() && a < b {
            Ok(VolumeRange([a, b]))
        } else {
            Err(format!("[{a}, {b}]: need finite MIN < MAX"))
        }
    }
}

/// A slice's opacity: a number in [0, 1] or `"tf"`.
#[derive(Deserialize, Debug, Clone)]
#[serde(untagged)]
pub enum SliceOpacityToml {
    /// A constant.
    Number(f64),
    /// `"tf"`.
    Text(String),
}

/// `[[slice]]`: `at` is a `--slice` plane (`k=40`, `j=0.5`, `z=12mm`, `plane:...`).
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct SliceToml {
    pub at: Spanned<String>,
    pub opacity: Option<SliceOpacityToml>,
    pub color: Option<String>,
}

/// The volume request of a scene file in `dir`; `err(span, message)` makes the located error.
pub fn volume_request(
    v: Option<&VolumeToml>,
    slices: &[SliceToml],
    dir: &Path,
    err: impl Fn(Option<std::ops::Range<usize>>, &str) -> RequestError,
) -> Result<Option<VolumeRequest>, RequestError> {
    let Some(v) = v else {
        return match slices.first() {
            Some(s) => Err(err(
                Some(s.at.span()),
                "[[slice]] needs a [volume] table with the `file` it slices",
            )),
            None => Ok(None),
        };
    };
    let p = dir.join(v.file.get_ref());
    if !p.is_file() {
        return Err(err(
            Some(v.file.span()),
            &format!("volume file `{}` not found", p.display()),
        ));
    }
    let mut r = VolumeRequest::new(&p.to_string_lossy(), v.index);
    if let Some(tf) = &v.tf {
        r.tf = tf.0.clone();
    }
    r.range = v.range.map(|x| x.0);
    if let Some(c) = &v.colormap {
        r.colormap = c.clone();
    }
    if let Some(u) = v.unit {
        r.unit = u.0 as f64;
    }
    if let Some(s) = v.step {
        r.step = s.0;
    }
    r.nearest = v.nearest.unwrap_or(false);
    r.shading = v.shading.unwrap_or(false);
    for s in slices {
        let mut spec = s.at.get_ref().clone();
        match &s.opacity {
            Some(SliceOpacityToml::Number(a)) => spec += &format!(":opacity={a}"),
            Some(SliceOpacityToml::Text(t)) => spec += &format!(":opacity={t}"),
            None => {}
        }
        if let Some(c) = &s.color {
            spec += &format!(":color={c}");
        }
        let slice = parse_slice(&spec).map_err(|e| err(Some(s.at.span()), &e))?;
        r.slices.push(slice);
    }
    Ok(Some(r))
}
