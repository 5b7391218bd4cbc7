//! The scene file's keys, as serde types. Every table denies unknown keys, and every value is
//! checked while it is deserialized (the `try_from` newtypes), so the toml crate reports each bad
//! value with the span of the value itself. docs/scene-files.md documents each key.

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use toml::Spanned;

use crate::value::{parse_light, parse_size};
use crate::{
    CameraPreset, FileMaterial as MaterialToml, LightSpec, MaterialKind as MaterialArg, Renderer,
    ToneCurve as TonemapArg, TransparencyMode as TransparencyArg,
};

/// A whole scene file.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct SceneToml {
    /// Data files: `data = "file"`, one `[data]` table or several `[[data]]` tables.
    pub data: Option<Spanned<DataList>>,
    #[serde(default)]
    pub camera: CameraToml,
    #[serde(default)]
    pub render: RenderToml,
    /// `[[mesh]]`: context meshes.
    pub mesh: Option<Vec<MeshToml>>,
    /// `[[clip]]`: clips.
    pub clip: Option<Vec<ClipToml>>,
    /// The volume beside the tubes (`[volume]`, see `volume.rs`).
    pub volume: Option<super::volume::VolumeToml>,
    /// Slices through it (`[[slice]]`).
    #[serde(default)]
    pub slice: Vec<super::volume::SliceToml>,
}

/// One `[[mesh]]` table: a context mesh beside the tubes.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct MeshToml {
    /// Path relative to the scene file.
    pub file: Spanned<String>,
    pub color: Option<Rgb>,
    pub opacity: Option<Unit>,
    pub material: Option<MaterialArg>,
}

/// One `[[clip]]` table: `shape` in the `--clip` syntax (options included), `on` what it cuts.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub struct ClipToml {
    pub shape: Spanned<String>,
    pub cap: Option<bool>,
    pub invert: Option<bool>,
    pub on: Option<Spanned<String>>,
}

/// One data file and how it becomes tubes.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct DataToml {
    /// Path relative to the scene file, or `demo`.
    pub file: Option<Spanned<String>>,
    pub translate: Option<Vec3>,
    pub rotate: Option<Rotation>,
    pub scale: Option<Positive>,
    pub radius: Option<Positive>,
    pub radius_scale: Option<Positive>,
    pub radius_by: Option<String>,
    pub radius_range: Option<Range>,
    pub color_by: Option<String>,
    pub colormap: Option<String>,
    pub color_range: Option<Range>,
    pub color: Option<Rgb>,
    pub types: Option<Types>,
    pub material: Option<MaterialKey>,
    pub opacity: Option<Unit>,
    pub opacity_by: Option<String>,
    pub opacity_range: Option<Range>,
    pub opacity_tf: Option<OpacityTf>,
    pub emission_by: Option<String>,
    pub emission_range: Option<Range>,
    /// Volumes sampled onto the points: `"FILE[:INDEX][:NAME]"` or a list of them.
    pub sample: Option<Spanned<crate::sample::SampleList>>,
    /// What points outside a sampled volume get: `"nan"`, `"nearest"` or a number.
    pub sample_outside: Option<Spanned<toml::Value>>,
}

/// `[camera]`.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct CameraToml {
    pub preset: Option<CameraPreset>,
    pub pos: Option<Vec3>,
    pub target: Option<Vec3>,
    pub up: Option<NonZeroVec3>,
    pub fovy: Option<Fovy>,
    pub view: Option<ViewKey>,
    pub orbit: Option<Finite>,
    pub elevation: Option<Finite>,
}

/// `[render]`.
#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
pub struct RenderToml {
    pub renderer: Option<Renderer>,
    pub spp: Option<Spp>,
    pub seed: Option<u64>,
    pub max_depth: Option<MaxDepth>,
    pub ao_samples: Option<AoSamples>,
    pub ao_distance: Option<Positive>,
    pub min_pixel_width: Option<PixelWidth>,
    pub exposure: Option<Finite>,
    pub tonemap: Option<TonemapArg>,
    pub background: Option<Rgb>,
    pub size: Option<Size>,
    pub time_limit: Option<Positive>,
    pub lights: Option<Vec<LightKey>>,
    pub transparency: Option<TransparencyArg>,
}

/// The material of one data file: `"plastic"` or `{ type = "plastic", roughness = 0.2 }`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialKey(pub MaterialToml);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialTable {
    #[serde(rename = "type")]
    kind: MaterialArg,
    roughness: Option<Unit>,
    emission: Option<NonNegative>,
    color: Option<Rgb>,
}

impl<'de> Deserialize<'de> for MaterialKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MaterialKey;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a material name or a table { type = NAME, roughness, emission, color }",
                )
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<MaterialKey, E> {
                let kind = MaterialArg::deserialize(de::value::StrDeserializer::<E>::new(s))?;
                Ok(MaterialKey(MaterialToml {
                    kind,
                    roughness: None,
                    emission: None,
                    color: None,
                }))
            }
            fn visit_map<M: MapAccess<'de>>(self, m: M) -> Result<MaterialKey, M::Error> {
                let t = MaterialTable::deserialize(de::value::MapAccessDeserializer::new(m))?;
                Ok(MaterialKey(MaterialToml {
                    kind: t.kind,
                    roughness: t.roughness.map(|v| v.0),
                    emission: t.emission.map(|v| v.0),
                    color: t.color.map(|v| v.0),
                }))
            }
        }
        d.deserialize_any(V)
    }
}

/// `data = "file"`, `[data]` or `[[data]]`: always a list of entries.
#[derive(Debug, Default)]
pub struct DataList(pub Vec<DataToml>);

impl<'de> Deserialize<'de> for DataList {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = DataList;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a file name, a [data] table or [[data]] tables")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<DataList, E> {
                Ok(DataList(vec![DataToml {
                    file: Some(Spanned::new(0..0, s.to_string())),
                    ..DataToml::default()
                }]))
            }
            fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<DataList, S::Error> {
                let mut v = Vec::new();
                while let Some(e) = s.next_element::<DataToml>()? {
                    v.push(e);
                }
                Ok(DataList(v))
            }
            fn visit_map<M: MapAccess<'de>>(self, m: M) -> Result<DataList, M::Error> {
                let e = DataToml::deserialize(de::value::MapAccessDeserializer::new(m))?;
                Ok(DataList(vec![e]))
            }
        }
        d.deserialize_any(V)
    }
}

/// SWC types: `"axon,dendrite"` or `["axon", 7]`, kept in the `--types` form.
#[derive(Debug, Clone)]
pub struct Types(pub String);

impl<'de> Deserialize<'de> for Types {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Item {
            Name(String),
            Id(i64),
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Types;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a comma-separated string or a list of type names and numbers")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Types, E> {
                Ok(Types(s.to_string()))
            }
            fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Types, S::Error> {
                let mut v = Vec::new();
                while let Some(e) = s.next_element::<Item>()? {
                    v.push(match e {
                        Item::Name(n) => n,
                        Item::Id(i) => i.to_string(),
                    });
                }
                Ok(Types(v.join(",")))
            }
        }
        d.deserialize_any(V)
    }
}

/// Image size: `"640x480"` or `[640, 480]`.
#[derive(Debug, Clone, Copy)]
pub struct Size(pub (u32, u32));

impl<'de> Deserialize<'de> for Size {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Size;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("\"WIDTHxHEIGHT\" or [WIDTH, HEIGHT]")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Size, E> {
                parse_size(s).map(Size).map_err(E::custom)
            }
            fn visit_seq<S: SeqAccess<'de>>(self, mut s: S) -> Result<Size, S::Error> {
                let w: u32 = s
                    .next_element()?
                    .ok_or_else(|| de::Error::custom("size needs [WIDTH, HEIGHT]"))?;
                let h: u32 = s
                    .next_element()?
                    .ok_or_else(|| de::Error::custom("size needs [WIDTH, HEIGHT]"))?;
                if s.next_element::<u32>()?.is_some() {
                    return Err(de::Error::custom("size needs [WIDTH, HEIGHT]"));
                }
                parse_size(&format!("{w}x{h}"))
                    .map(Size)
                    .map_err(de::Error::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// A rotation: `{ axis = [X, Y, Z], degrees = A }` or `{ euler = [RX, RY, RZ] }` (degrees,
/// about x, then y, then z: R = Rz Ry Rx). Stored as a row-major 3x3 matrix.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(try_from = "RotationTable")]
pub struct Rotation(pub [[f64; 3]; 3]);

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RotationTable {
    axis: Option<[f64; 3]>,
    degrees: Option<f64>,
    euler: Option<[f64; 3]>,
}

fn mat_mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Rotation matrix about the unit axis `k` by `deg` degrees.
fn axis_angle(k: [f64; 3], deg: f64) -> [[f64; 3]; 3] {
    let (s, c) = deg.rem_euclid(360.0).to_radians().sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = k;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

impl TryFrom<RotationTable> for Rotation {
    type Error = String;
    fn try_from(t: RotationTable) -> Result<Self, String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match (t.axis, t.degrees, t.euler) {
            (Some(a), Some(d), None) => {
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !finite(&a) || !d.is_finite() || n == 0.0 {
                    return Err("rotate: axis must be finite and non-zero, degrees finite".into());
                }
                Ok(Rotation(axis_angle(a.map(|v| v / n), d)))
            }
            (None, None, Some(e)) => {
                if !finite(&e) {
                    return Err("rotate: euler angles must be finite".into());
                }
                let rx = axis_angle([1.0, 0.0, 0.0], e[0]);
                let ry = axis_angle([0.0, 1.0, 0.0], e[1]);
                let rz = axis_angle([0.0, 0.0, 1.0], e[2]);
                Ok(Rotation(mat_mul(rz, mat_mul(ry, rx))))
            }
            _ => Err(
                "rotate: give either { axis = [X, Y, Z], degrees = A } or { euler = [RX, RY, RZ] }"
                    .into(),
            ),
        }
    }
}

/// A light in the `--light` forms, parsed by the same parser.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "String")]
pub struct LightKey(pub LightSpec);

impl TryFrom<String> for LightKey {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        parse_light(&s).map(LightKey)
    }
}

/// Declares an f32-valued checked newtype.
macro_rules! scalar {
    ($(#[$m:meta])* $name:ident, $what:literal, |$v:ident| $check:expr) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
        #[serde(try_from = "f64")]
        pub struct $name(pub f32);

        impl TryFrom<f64> for $name {
            type Error = String;
            fn try_from($v: f64) -> Result<Self, String> {
                if $v.is_finite() && $check {
                    Ok($name($v as f32))
                } else {
                    Err(format!("{} is not {}", $v, $what))
                }
            }
        }
    };
}

scalar!(
    /// A finite number > 0.
    Positive, "a positive number", |v| v > 0.0
);
scalar!(
    /// A finite number >= 0.
    NonNegative, "a number >= 0", |v| v >= 0.0
);
scalar!(
    /// A number in [0, 1].
    Unit, "a number in [0, 1]", |v| (0.0..=1.0).contains(&v)
);
scalar!(
    /// Any finite number.
    Finite, "a finite number", |v| !v.is_nan()
);
scalar!(
    /// A vertical field of view in (0, 180) degrees.
    Fovy, "a field of view in (0, 180) degrees", |v| v > 0.0 && v < 180.0
);

/// Declares a u32-valued checked newtype with an inclusive range.
macro_rules! count {
    ($(#[$m:meta])* $name:ident, $lo:literal..=$hi:literal) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
        #[serde(try_from = "i64")]
        pub struct $name(pub u32);

        impl TryFrom<i64> for $name {
            type Error = String;
            fn try_from(v: i64) -> Result<Self, String> {
                if ($lo..=$hi).contains(&v) {
                    Ok($name(v as u32))
                } else {
                    Err(format!("{v} is outside {}..={}", $lo, $hi))
                }
            }
        }
    };
}

count!(
    /// Samples per pixel.
    Spp, 1..=1_000_000
);
count!(
    /// Path length limit.
    MaxDepth, 1..=100_000
);
count!(
    /// Ambient-occlusion rays per sample.
    AoSamples, 0..=4096
);

/// Three finite numbers.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "[f64; 3]")]
pub struct Vec3(pub [f64; 3]);

impl TryFrom<[f64; 3]> for Vec3 {
    type Error = String;
    fn try_from(v: [f64; 3]) -> Result<Self, String> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vec3(v))
        } else {
            Err(format!("{v:?} has a non-finite component"))
        }
    }
}

/// Three finite numbers, not all zero.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "[f64; 3]")]
pub struct NonZeroVec3(pub [f64; 3]);

impl TryFrom<[f64; 3]> for NonZeroVec3 {
    type Error = String;
    fn try_from(v: [f64; 3]) -> Result<Self, String> {
        let v = Vec3::try_from(v)?.0;
        if v.iter().all(|&x| x == 0.0) {
            Err("the vector must not be zero".into())
        } else {
            Ok(NonZeroVec3(v))
        }
    }
}

/// `min_pixel_width`: pixels in [0, 1000].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct PixelWidth(pub f32);

impl TryFrom<f64> for PixelWidth {
    type Error = String;
    fn try_from(v: f64) -> Result<Self, String> {
        crate::value::parse_pixel_width(&v.to_string()).map(PixelWidth)
    }
}

/// `view`: `[X, Y, Z]` (not zero) or a named view (`"sagittal"`, ...; `value::NAMED_VIEWS`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "ViewRaw")]
pub struct ViewKey(pub crate::value::ViewDir);

/// What a `view` key may hold before it is checked.
#[derive(Deserialize)]
#[serde(untagged)]
pub enum ViewRaw {
    Name(String),
    Vector([f64; 3]),
}

impl TryFrom<ViewRaw> for ViewKey {
    type Error = String;
    fn try_from(v: ViewRaw) -> Result<Self, String> {
        match v {
            ViewRaw::Name(n) if !n.contains(',') => crate::value::parse_view(&n).map(ViewKey),
            ViewRaw::Name(n) => Err(format!("`{n}`: write a vector as [X, Y, Z]")),
            ViewRaw::Vector(d) => Ok(ViewKey(crate::value::ViewDir {
                dir: NonZeroVec3::try_from(d)?.0,
                up: None,
            })),
        }
    }
}

/// A linear RGB colour, each component in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "[f64; 3]")]
pub struct Rgb(pub [f32; 3]);

impl TryFrom<[f64; 3]> for Rgb {
    type Error = String;
    fn try_from(v: [f64; 3]) -> Result<Self, String> {
        if v.iter().all(|c| (0.0..=1.0).contains(c)) {
            Ok(Rgb(v.map(|c| c as f32)))
        } else {
            Err(format!("{v:?}: colour components must lie in [0, 1]"))
        }
    }
}

/// An opacity transfer function, `X:A,...` as `--opacity-tf` takes it; checked even where no
/// `opacity_by` uses it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "String")]
pub struct OpacityTf(pub String);

impl TryFrom<String> for OpacityTf {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        crate::value::parse_opacity_tf(&s).map(OpacityTf)
    }
}

/// `[MIN, MAX]` with MIN < MAX, both finite.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(try_from = "[f64; 2]")]
pub struct Range(pub [f32; 2]);

impl TryFrom<[f64; 2]> for Range {
    type Error = String;
    fn try_from([a, b]: [f64; 2]) -> Result<Self, String> {
        if a.is_finite() && b.is_finite() && a < b {
            Ok(Range([a as f32, b as f32]))
        } else {
            Err(format!("[{a}, {b}]: need finite MIN < MAX"))
        }
    }
}
