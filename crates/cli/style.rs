//! From a loaded file to the tube set that is rendered: SWC type selection, the radius rule and
//! the colour rule the command line asks for (`--types`, `--radius`, `--radius-by`,
//! `--color-by`, `--colormap`). Attributes stay general (per point or per line, any number of
//! components) so opacity by attribute can reuse the same plumbing.

use anyhow::{bail, Context, Result};
use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_math::Sphere;
use gtubes_render::Colormap;
use gtubes_tubes::{TubeSet, NO_PARENT};

use crate::flags::StyleArgs;

/// SWC type names (the standard's 1..4) accepted by `--types`, with the colours `--color-by
/// type` uses (soma red, axon blue, basal dendrite gold, apical dendrite green; custom types get
/// hues of their own).
const TYPE_NAMES: [(&str, &[i32]); 6] = [
    ("soma", &[1]),
    ("axon", &[2]),
    ("basal", &[3]),
    ("apical", &[4]),
    ("dendrite", &[3, 4]),
    ("undefined", &[0]),
];

fn type_color(t: i32) -> [f32; 3] {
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
fn hue(i: u32) -> [f32; 3] {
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
fn radius_attribute(loaded: &Loaded) -> Option<&Attribute> {
    if !loaded.radius_is_default {
        return None;
    }
    loaded.attributes.iter().find(|a| {
        a.per == Per::Point
            && a.components == 1
            && a.values.len() == loaded.tubes.len()
            && a.name.to_ascii_lowercase().contains("radius")
    })
}

/// Parses `--types axon,dendrite,7`.
fn parse_types(list: &str) -> Result<Vec<i32>> {
    let mut out = Vec::new();
    for t in list.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        if let Some((_, ids)) = TYPE_NAMES.iter().find(|(n, _)| n.eq_ignore_ascii_case(t)) {
            out.extend_from_slice(ids);
        } else if let Ok(id) = t.parse::<i32>() {
            out.push(id);
        } else {
            let names: Vec<&str> = TYPE_NAMES.iter().map(|(n, _)| *n).collect();
            bail!(
                "--types: unknown type `{t}` (use {} or a number)",
                names.join(", ")
            );
        }
    }
    if out.is_empty() {
        bail!("--types: empty list");
    }
    Ok(out)
}

/// The line (index into `loaded.lines`) of every point: walks each point up to its root once,
/// memoised, without recursion.
fn line_of_points(loaded: &Loaded) -> Vec<u32> {
    let parent = &loaded.tubes.parent;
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
fn per_point<'a>(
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

fn find_attr<'a>(loaded: &'a Loaded, name: &str, flag: &str) -> Result<&'a Attribute> {
    loaded.attribute(name).with_context(|| {
        let have: Vec<&str> = loaded.attributes.iter().map(|a| a.name.as_str()).collect();
        if have.is_empty() {
            format!("{flag}: the input has no attribute `{name}` (it has no attributes)")
        } else {
            format!(
                "{flag}: the input has no attribute `{name}` (it has: {})",
                have.join(", ")
            )
        }
    })
}

/// Scalar of a tuple: the value itself, or the length of a vector.
fn scalar(v: &[f32]) -> f32 {
    if v.len() == 1 {
        v[0]
    } else {
        v.iter().map(|x| x * x).sum::<f32>().sqrt()
    }
}

/// Finite min and max, or an error naming the attribute when there are none.
fn range(values: &[f32], name: &str) -> Result<(f32, f32)> {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    if lo > hi {
        bail!("attribute `{name}` has no finite values");
    }
    Ok((lo, hi))
}

fn normalise(v: f32, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo {
        (v - lo) / (hi - lo)
    } else {
        0.5
    }
}

/// Applies the style flags; prints notes about defaults to stderr.
pub fn apply(loaded: Loaded, s: &StyleArgs) -> Result<TubeSet> {
    let n = loaded.tubes.len();
    let mut lines = None;
    let mut points = loaded.tubes.points.clone();

    // Radius.
    if let Some(r) = s.radius {
        points.iter_mut().for_each(|p| p.radius = r);
    } else if let Some(name) = &s.radius_by {
        let attr = find_attr(&loaded, name, "--radius-by")?;
        let vals: Vec<f32> = per_point(&loaded, attr, &mut lines)
            .iter()
            .map(|v| scalar(v))
            .collect();
        let span = range(&vals, name)?;
        let [lo, hi] = s
            .radius_range
            .context("--radius-by needs --radius-range MIN,MAX")?;
        for (p, v) in points.iter_mut().zip(&vals) {
            let t = if v.is_finite() {
                normalise(*v, span)
            } else {
                0.0
            };
            p.radius = lo + (hi - lo) * t;
        }
    } else if let Some(attr) = radius_attribute(&loaded) {
        // VTK users hand vtkTubeFilter a point array called "radius" (or "TubeRadius"):
        // take it as the radius itself, as that filter's VaryRadiusByAbsoluteScalar does.
        for (p, v) in points.iter_mut().zip(attr.values.iter()) {
            if v.is_finite() && *v >= 0.0 {
                p.radius = *v;
            }
        }
        eprintln!("gtubes: note: radius from the point array `{}`", attr.name);
    } else if loaded.radius_is_default && n > 0 {
        eprintln!(
            "gtubes: note: the input has no radii; using {} (set --radius R or --radius-by ATTR)",
            loaded.tubes.points[0].radius
        );
    }
    if s.radius_scale != 1.0 {
        points.iter_mut().for_each(|p| p.radius *= s.radius_scale);
    }

    // Colour.
    let colors: Vec<[f32; 3]> = match (&s.color_by, s.color) {
        (Some(by), _) => color_by(&loaded, by, s, &mut lines)?,
        (None, Some(c)) => vec![c; n],
        (None, None) => loaded.tubes.colors.clone(),
    };

    // Type selection last, so ranges and line colours are those of the whole file.
    let keep: Option<Vec<bool>> = match &s.types {
        None => None,
        Some(list) => {
            if loaded.point_type.is_empty() {
                bail!("--types: the input has no type column (only SWC files have one)");
            }
            let want = parse_types(list)?;
            Some(loaded.point_type.iter().map(|t| want.contains(t)).collect())
        }
    };
    let parent = &loaded.tubes.parent;
    let (points, parents, colors) = match keep {
        None => {
            let p: Vec<i64> = parent
                .iter()
                .map(|&p| if p == NO_PARENT { -1 } else { p as i64 })
                .collect();
            (points, p, colors)
        }
        Some(keep) => {
            let mut new_index = vec![u32::MAX; n];
            let mut k = 0;
            for i in 0..n {
                if keep[i] {
                    new_index[i] = k;
                    k += 1;
                }
            }
            if k == 0 {
                bail!(
                    "--types {}: no point has one of these types",
                    s.types.as_deref().unwrap_or("")
                );
            }
            let pts: Vec<Sphere> = (0..n).filter(|&i| keep[i]).map(|i| points[i]).collect();
            let par: Vec<i64> = (0..n)
                .filter(|&i| keep[i])
                .map(|i| match parent[i] {
                    NO_PARENT => -1,
                    p if new_index[p as usize] == u32::MAX => -1, // parent removed: a new root
                    p => new_index[p as usize] as i64,
                })
                .collect();
            let col = if colors.is_empty() {
                colors
            } else {
                (0..n).filter(|&i| keep[i]).map(|i| colors[i]).collect()
            };
            (pts, par, col)
        }
    };
    let set = TubeSet::new(points, &parents).context("styled tube set")?;
    Ok(if colors.is_empty() {
        set
    } else {
        set.with_colors(colors)?
    })
}

fn color_by(
    loaded: &Loaded,
    by: &str,
    s: &StyleArgs,
    lines: &mut Option<Vec<u32>>,
) -> Result<Vec<[f32; 3]>> {
    let n = loaded.tubes.len();
    let cmap = Colormap::by_name(&s.colormap).with_context(|| {
        format!(
            "--colormap: unknown map `{}` (use {})",
            s.colormap,
            gtubes_render::COLORMAPS.join(", ")
        )
    })?;
    let t = &loaded.tubes;
    Ok(match by {
        // Tractography's convention: |dx|, |dy|, |dz| of the local direction as red, green, blue.
        "direction" => {
            let mut dir = vec![gtubes_math::Vec3::ZERO; n];
            for i in 0..n {
                let p = t.parent[i];
                if p != NO_PARENT {
                    let d = t.points[i].center - t.points[p as usize].center;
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
                bail!("--color-by type: the input has no type column (only SWC files have one)");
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
            if attr.components == 3 && s.color_range.is_none() {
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
                let span = match s.color_range {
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
