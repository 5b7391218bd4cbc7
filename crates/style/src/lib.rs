//! Colouring rules shared by the `gtubes` command line (`--color-by`, `--colormap`,
//! `--color-range`, `--types`) and the interactive viewer's colour keys: from a
//! [`gtubes_formats::Loaded`] to one linear RGB colour per point.
//!
//! A colour source is an attribute name, `direction` (|dx|, |dy|, |dz| as red, green, blue),
//! `type` (SWC types) or `line` (a hue per line or tree). Per-line attributes are repeated along
//! their line; vector attributes are coloured by their length, except 3-component ones, which
//! are taken as RGB.

/// Why a style rule cannot be applied; the messages name the flag (`--types`, `--color-by`, ...)
/// the rule comes from.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StyleError {
    /// `--types` names a type that is neither a known name nor a number.
    #[error("--types: unknown type `{name}` (use {known} or a number)")]
    UnknownType {
        /// The word given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// `--types` lists nothing.
    #[error("--types: empty list")]
    EmptyTypes,
    /// A rule names an attribute the input does not have.
    #[error("{flag}: the input has no attribute `{name}` ({})", if have.is_empty() { "it has no attributes".to_string() } else { format!("it has: {}", have.join(", ")) })]
    NoAttribute {
        /// The flag that named it.
        flag: String,
        /// The attribute asked for.
        name: String,
        /// The attributes the input has.
        have: Vec<String>,
    },
    /// An attribute has no finite value, so it has no range.
    #[error("attribute `{0}` has no finite values")]
    NoFiniteValues(String),
    /// `--colormap` names no known map.
    #[error("--colormap: unknown map `{0}` (use {known})", known = gtubes_render::COLORMAPS.join(", "))]
    UnknownColormap(String),
    /// `--color-by type` on an input without SWC types.
    #[error("--color-by type: the input has no type column (only SWC files have one)")]
    NoTypeColumn,
    /// A malformed `--opacity-tf`.
    #[error("--opacity-tf: {0}")]
    TransferFunction(String),
}

type Result<T> = std::result::Result<T, StyleError>;
use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_render::Colormap;
use gtubes_tubes::NO_PARENT;

/// SWC type names (the standard's 1..4) accepted by `--types`, with the colours `--color-by
/// type` uses (soma red, axon blue, basal dendrite gold, apical dendrite green; custom types get
/// hues of their own).
pub const TYPE_NAMES: [(&str, &[i32]); 6] = [
    ("soma", &[1]),
    ("axon", &[2]),
    ("basal", &[3]),
    ("apical", &[4]),
    ("dendrite", &[3, 4]),
    ("undefined", &[0]),
];

pub fn type_color(t: i32) -> [f32; 3] {
    match t {
        1 => [0.80, 0.15, 0.12],
        2 => [0.15, 0.35, 0.85],
        3 => [0.85, 0.65, 0.20],
        4 => [0.25, 0.70, 0.30],
        0 => [0.5, 0.5, 0.5],
        _ => hue(t as u32),
    }
}

/// A well-spread colour for index `i` (golden-ratio hue steps), linear RGB.
pub fn hue(i: u32) -> [f32; 3] {
    let h = (i as f32 * 0.618_034).fract() * 6.0;
    let x = 1.0 - ((h % 2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|c: f32| 0.08 + 0.8 * c * c)
}

/// A per-point scalar named like a radius, when the file gave no radii of its own.
pub fn radius_attribute(loaded: &Loaded) -> Option<&Attribute> {
    if !loaded.radius_is_default {
        return None;
    }
    loaded.attributes.iter().find(|a| {
        a.per == Per::Point
            && a.values.len() == loaded.tubes.len()
            && gtubes_formats::names_a_radius(&a.name, a.components)
    })
}

/// Parses `--types axon,dendrite,7`.
pub fn parse_types(list: &str) -> Result<Vec<i32>> {
    let mut out = Vec::new();
    for t in list.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        if let Some((_, ids)) = TYPE_NAMES.iter().find(|(n, _)| n.eq_ignore_ascii_case(t)) {
            out.extend_from_slice(ids);
        } else if let Ok(id) = t.parse::<i32>() {
            out.push(id);
        } else {
            let names: Vec<&str> = TYPE_NAMES.iter().map(|(n, _)| *n).collect();
            return Err(StyleError::UnknownType {
                name: t.to_string(),
                known: names.join(", "),
            });
        }
    }
    if out.is_empty() {
        return Err(StyleError::EmptyTypes);
    }
    Ok(out)
}

/// The line (index into `loaded.lines`) of every point: walks each point up to its root once,
/// memoised, without recursion.
pub fn line_of_points(loaded: &Loaded) -> Vec<u32> {
    let parent = loaded.tubes.parent();
    let n = parent.len();
    const UNSET: u32 = u32::MAX;
    let mut line = vec![UNSET; n];
    for (k, &root) in loaded.lines.iter().enumerate() {
        line[root as usize] = k as u32;
    }
    let mut path = Vec::new();
    for i in 0..n {
        let mut j = i;
        while line[j] == UNSET {
            path.push(j);
            j = parent[j] as usize; // validated: no cycles, every chain ends at a root
        }
        let l = line[j];
        for p in path.drain(..) {
            line[p] = l;
        }
    }
    line
}

/// One tuple of `attr` per point (per-line values repeated along their line).
pub fn per_point<'a>(
    loaded: &Loaded,
    attr: &'a Attribute,
    lines: &mut Option<Vec<u32>>,
) -> Vec<&'a [f32]> {
    let c = attr.components;
    match attr.per {
        Per::Point => attr.values.chunks_exact(c).collect(),
        Per::Line => {
            let l = lines.get_or_insert_with(|| line_of_points(loaded));
            l.iter()
                .map(|&k| &attr.values[k as usize * c..(k as usize + 1) * c])
                .collect()
        }
    }
}

/// The attribute `name`, or an error for `flag` listing the attributes the input has.
pub fn find_attr<'a>(loaded: &'a Loaded, name: &str, flag: &str) -> Result<&'a Attribute> {
    loaded
        .attribute(name)
        .ok_or_else(|| StyleError::NoAttribute {
            flag: flag.to_string(),
            name: name.to_string(),
            have: loaded.attributes.iter().map(|a| a.name.clone()).collect(),
        })
}

/// Scalar of a tuple: the value itself, or the length of a vector.
pub fn scalar(v: &[f32]) -> f32 {
    if v.len() == 1 {
        v[0]
    } else {
        v.iter().map(|x| x * x).sum::<f32>().sqrt()
    }
}

/// Finite min and max, or an error naming the attribute when there are none.
pub fn range(values: &[f32], name: &str) -> Result<(f32, f32)> {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    if lo > hi {
        return Err(StyleError::NoFiniteValues(name.to_string()));
    }
    Ok((lo, hi))
}

/// `v` mapped from `lo..hi` to 0..1 (0.5 for an empty span).
pub fn normalise(v: f32, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo {
        (v - lo) / (hi - lo)
    } else {
        0.5
    }
}

/// One colour per point for the source `by` (an attribute name, `direction`, `type` or `line`),
/// scalars mapped through `colormap` over `color_range` (default: the finite range of the
/// values). `lines` caches the line of every point between calls ([`line_of_points`]).
pub fn color_by(
    loaded: &Loaded,
    by: &str,
    colormap: &str,
    color_range: Option<[f32; 2]>,
    lines: &mut Option<Vec<u32>>,
) -> Result<Vec<[f32; 3]>> {
    let n = loaded.tubes.len();
    let cmap = Colormap::by_name(colormap)
        .ok_or_else(|| StyleError::UnknownColormap(colormap.to_string()))?;
    let t = &loaded.tubes;
    Ok(match by {
        // Tractography's convention: |dx|, |dy|, |dz| of the local direction as red, green, blue.
        "direction" => {
            let mut dir = vec![gtubes_math::Vec3::ZERO; n];
            for i in 0..n {
                let p = t.parent()[i];
                if p != NO_PARENT {
                    let d = t.points()[i].center - t.points()[p as usize].center;
                    dir[i] += d;
                    dir[p as usize] += d; // a root takes its children's direction
                }
            }
            dir.iter()
                .map(|d| d.normalize_or_zero().abs().to_array())
                .collect()
        }
        "type" => {
            if loaded.point_type.is_empty() {
                return Err(StyleError::NoTypeColumn);
            }
            loaded.point_type.iter().map(|&ty| type_color(ty)).collect()
        }
        "line" => {
            let l = lines.get_or_insert_with(|| line_of_points(loaded));
            l.iter().map(|&k| hue(k)).collect()
        }
        name => {
            let attr = find_attr(loaded, name, "--color-by")?;
            let tuples = per_point(loaded, attr, lines);
            if attr.components == 3 && color_range.is_none() {
                // An RGB attribute (TrackVis `colors`, TRX `colors.3`): shown as it is, in 0..255
                // or 0..1 as the file has it.
                let max = attr
                    .values
                    .iter()
                    .cloned()
                    .filter(|v| v.is_finite())
                    .fold(0.0, f32::max);
                let k = if max > 1.0 { 1.0 / 255.0 } else { 1.0 };
                tuples
                    .iter()
                    .map(|v| {
                        [0, 1, 2].map(|c| {
                            gtubes_render::colormap::srgb_to_linear(
                                (v[c] * k * 255.0).clamp(0.0, 255.0) as u8,
                            )
                        })
                    })
                    .collect()
            } else {
                let vals: Vec<f32> = tuples.iter().map(|v| scalar(v)).collect();
                let span = match color_range {
                    Some([lo, hi]) => (lo, hi),
                    None => range(&vals, name)?,
                };
                vals.iter()
                    .map(|&v| cmap.eval(normalise(v, span)))
                    .collect()
            }
        }
    })
}

/// The colour sources `loaded` offers, in the order the viewer cycles them: each attribute with
/// one value per point or per line, then `direction`, `type` (when there is a type column) and
/// `line`.
pub fn color_sources(loaded: &Loaded) -> Vec<String> {
    let n_lines = loaded.lines.len();
    let mut out: Vec<String> = loaded
        .attributes
        .iter()
        .filter(|a| {
            let count = match a.per {
                Per::Point => loaded.tubes.len(),
                Per::Line => n_lines,
            };
            a.components > 0 && a.values.len() == count * a.components
        })
        .map(|a| a.name.clone())
        .collect();
    out.push("direction".into());
    if !loaded.point_type.is_empty() {
        out.push("type".into());
    }
    out.push("line".into());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn types_parse() {
        assert_eq!(parse_types("axon, dendrite,7").unwrap(), vec![2, 3, 4, 7]);
        assert!(parse_types("axxon").is_err());
        assert!(parse_types("").is_err());
    }

    #[test]
    fn hues_are_distinct_and_in_range() {
        let a = hue(0);
        let b = hue(1);
        assert_ne!(a, b);
        for i in 0..100 {
            assert!(hue(i).iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
}

/// A piecewise-linear opacity transfer function over the attribute scaled to `[0, 1]`, as
/// ParaView's opacity editor draws one: `X:ALPHA` control points, linear in between, constant
/// beyond the first and last.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    points: Vec<(f32, f32)>,
}

impl TransferFunction {
    /// Parses `X:A,X:A,...` (X increasing, both in `[0, 1]`).
    pub fn parse(s: &str) -> Result<TransferFunction> {
        let mut points: Vec<(f32, f32)> = Vec::new();
        for part in s.split(',') {
            let (x, a) = part.split_once(':').ok_or_else(|| {
                StyleError::TransferFunction(format!("`{part}` is not X:ALPHA (in `{s}`)"))
            })?;
            let num = |v: &str| -> Result<f32> {
                match v.trim().parse::<f32>() {
                    Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
                    _ => Err(StyleError::TransferFunction(format!(
                        "`{v}` is not a number in [0, 1] (in `{s}`)"
                    ))),
                }
            };
            let (x, a) = (num(x)?, num(a)?);
            if points.last().is_some_and(|&(px, _)| x <= px) {
                return Err(StyleError::TransferFunction(format!(
                    "X must increase (`{part}` in `{s}`)"
                )));
            }
            points.push((x, a));
        }
        Ok(TransferFunction { points })
    }

    /// Opacity at `x` (attribute scaled to `[0, 1]`).
    pub fn eval(&self, x: f32) -> f32 {
        let p = &self.points;
        let (x0, a0) = p[0];
        if x <= x0 {
            return a0;
        }
        for w in p.windows(2) {
            let ((xa, aa), (xb, ab)) = (w[0], w[1]);
            if x <= xb {
                return aa + (ab - aa) * (x - xa) / (xb - xa);
            }
        }
        p[p.len() - 1].1
    }
}

/// One opacity per point from attribute `by` (per point or per line): the attribute's scalar
/// scaled from `range` (default: its finite range) to `[0, 1]`, then through `tf`. Points whose
/// value is not finite get the transfer function's value at 0.
pub fn opacity_by(
    loaded: &Loaded,
    by: &str,
    range_: Option<[f32; 2]>,
    tf: &TransferFunction,
    lines: &mut Option<Vec<u32>>,
) -> Result<Vec<f32>> {
    let attr = find_attr(loaded, by, "--opacity-by")?;
    let vals: Vec<f32> = per_point(loaded, attr, lines)
        .iter()
        .map(|v| scalar(v))
        .collect();
    let span = match range_ {
        Some([lo, hi]) => (lo, hi),
        None => range(&vals, by)?,
    };
    Ok(vals
        .iter()
        .map(|&v| {
            let x = if v.is_finite() {
                normalise(v, span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            tf.eval(x)
        })
        .collect())
}

#[cfg(test)]
mod transfer_tests {
    use super::*;

    #[test]
    fn transfer_function_is_piecewise_linear() {
        let tf = TransferFunction::parse("0.2:0.1, 0.6:0.5,1:1").unwrap();
        assert_eq!(tf.eval(0.0), 0.1);
        assert!((tf.eval(0.4) - 0.3).abs() < 1e-6);
        assert!((tf.eval(0.8) - 0.75).abs() < 1e-6);
        assert_eq!(tf.eval(1.0), 1.0);
        for bad in ["", "0.5", "0:2", "0.5:0.1,0.4:0.2", "a:b", "0:0.1,0:0.2"] {
            assert!(TransferFunction::parse(bad).is_err(), "{bad}");
        }
    }
}
