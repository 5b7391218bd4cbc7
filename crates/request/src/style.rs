//! From a loaded file to the tube set that is rendered: SWC type selection, the radius rule,
//! the colour, emission and opacity rules of a [`StyleSpec`] (`--types`, `--radius`,
//! `--radius-by`, `--color-by`, `--colormap`, ...). Attributes stay general (per point or per
//! line, any number of components) so opacity by attribute reuses the same plumbing.
//!
//! The colouring rules themselves live in `gtubes-style`, shared with the viewer's colour keys.

use gtubes_formats::Loaded;
use gtubes_math::Sphere;
use gtubes_style::{
    color_by, find_attr, normalise, opacity_by, parse_types, per_point, radius_attribute, range,
    scalar, TransferFunction,
};
use gtubes_tubes::{TubeSet, NO_PARENT};

use crate::{Report, RequestError, StyleSpec};

type Result<T> = std::result::Result<T, RequestError>;

/// Applies the style rules; notes about defaults go to `report`.
pub fn apply(loaded: Loaded, s: &StyleSpec, report: &impl Report) -> Result<TubeSet> {
    let n = loaded.tubes.len();
    // No rule and no radius array: the loader's tube set (validated there) is the result, as
    // the rules below would rebuild it (the same points, predecessors, colours and opacities;
    // loaders set no material ids), without copying and validating it a second time (at 30M
    // points that was a third of the load).
    if !s.changes_anything() && radius_attribute(&loaded).is_none() {
        debug_assert!(loaded.tubes.material().is_empty());
        if loaded.radius_is_default && n > 0 {
            report.note(&format!(
                "the input has no radii; using {} (set --radius R or --radius-by ATTR)",
                loaded.tubes.points()[0].radius
            ));
        }
        return Ok(loaded.tubes);
    }
    let mut lines = None;
    let mut points = loaded.tubes.points().to_vec();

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
        let [lo, hi] = s.radius_range.ok_or_else(|| {
            RequestError::Invalid("--radius-by needs --radius-range MIN,MAX".into())
        })?;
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
        report.note(&format!("radius from the point array `{}`", attr.name));
    } else if loaded.radius_is_default && n > 0 {
        report.note(&format!(
            "the input has no radii; using {} (set --radius R or --radius-by ATTR)",
            loaded.tubes.points()[0].radius
        ));
    }

    // Colour.
    let mut colors: Vec<[f32; 3]> = match (&s.color_by, s.color) {
        (Some(by), _) => color_by(&loaded, by, &s.colormap, s.color_range, &mut lines)?,
        (None, Some(c)) => vec![c; n],
        (None, None) => loaded.tubes.colors().to_vec(),
    };

    // Emission strength: an emissive tube radiates its colour times the strength, so the
    // attribute scales the colour (the paper's Fig. 7 lights neurons by activity this way).
    if let Some(name) = &s.emission_by {
        let attr = find_attr(&loaded, name, "--emission-by")?;
        let vals: Vec<f32> = per_point(&loaded, attr, &mut lines)
            .iter()
            .map(|v| scalar(v))
            .collect();
        let span = match s.emission_range {
            Some([lo, hi]) => (lo, hi),
            None => range(&vals, name)?,
        };
        if colors.is_empty() {
            colors = vec![gtubes_scene::SceneOptions::default().default_color; n];
        }
        for (c, v) in colors.iter_mut().zip(&vals) {
            let t = if v.is_finite() {
                normalise(*v, span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            *c = c.map(|x| x * t);
        }
    }

    // Opacity.
    let opacity: Vec<f32> = match &s.opacity_by {
        Some(by) => {
            let tf = TransferFunction::parse(&s.opacity_tf)?;
            opacity_by(&loaded, by, s.opacity_range, &tf, &mut lines)?
        }
        None => loaded.tubes.opacity().to_vec(),
    };

    // Type selection last, so ranges and line colours are those of the whole file.
    let keep: Option<Vec<bool>> = match &s.types {
        None => None,
        Some(list) => {
            if loaded.point_type.is_empty() {
                return Err(RequestError::Invalid(
                    "--types: the input has no type column (only SWC files have one)".into(),
                ));
            }
            let want = parse_types(list)?;
            Some(loaded.point_type.iter().map(|t| want.contains(t)).collect())
        }
    };
    let parent = loaded.tubes.parent();
    let (points, parents, colors, opacity) = match keep {
        None => {
            let p: Vec<i64> = parent
                .iter()
                .map(|&p| if p == NO_PARENT { -1 } else { p as i64 })
                .collect();
            (points, p, colors, opacity)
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
                return Err(RequestError::Invalid(format!(
                    "--types {}: no point has one of these types",
                    s.types.as_deref().unwrap_or("")
                )));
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
            let op = if opacity.is_empty() {
                opacity
            } else {
                (0..n).filter(|&i| keep[i]).map(|i| opacity[i]).collect()
            };
            (pts, par, col, op)
        }
    };
    let mut set = TubeSet::new(points, &parents)?;
    if !colors.is_empty() {
        set = set.with_colors(colors)?;
    }
    if !opacity.is_empty() {
        set = set.with_opacity(opacity)?;
    }
    if s.radius_scale != 1.0 {
        set.scale_radii(s.radius_scale)
            .map_err(|source| RequestError::Tubes {
                what: "--radius-scale".into(),
                source,
            })?;
    }
    Ok(set)
}
