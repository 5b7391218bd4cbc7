//! Loading the data files of a scene into one tube set.
//!
//! Merging: each file is loaded and styled on its own (its radius and colour ranges are its own),
//! then scaled, rotated and translated (`p' = R (s p) + t`, radii times `s`), and appended with
//! its predecessor indices offset by the points before it. Colour rules are evaluated in the
//! file's own frame, so `color_by = "direction"` keeps its anatomical meaning under a rotation.
//! Each file's points carry the id of its material (files with equal `material` keys share one),
//! and the shading settings get the list of those materials in id order; when every file agrees
//! there is one material and no ids at all, so such a scene renders exactly as one data file.

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};

use crate::{MaterialKind, Report, Request, RequestError};

/// Loads, styles, transforms and merges every data file of `req`.
pub(crate) fn merge(req: &Request, report: &impl Report) -> Result<TubeSet, RequestError> {
    let mut points: Vec<Sphere> = Vec::new();
    let mut parents: Vec<i64> = Vec::new();
    let mut colors: Vec<[f32; 3]> = Vec::new();
    // Per point: the file's `opacity` times its `opacity_by` rule; empty while all opaque.
    let mut opacity: Vec<f32> = Vec::new();
    let default_color = gtubes_scene::SceneOptions::default().default_color;
    let name = req
        .scene_file
        .as_ref()
        .map_or_else(|| "the request".to_string(), |p| p.display().to_string());
    let (slots, slot_of_file) = req.material_slots();
    if slots.len() > usize::from(u16::MAX) + 1 {
        return Err(RequestError::Invalid(format!(
            "{name}: {} different materials; at most {} are supported",
            slots.len(),
            usize::from(u16::MAX) + 1
        )));
    }
    let mut material: Vec<u16> = Vec::new();
    for (k, f) in req.data.iter().enumerate() {
        let what = || format!("{name}: {}", f.label);
        let in_file = |e: RequestError| RequestError::InData {
            label: what(),
            source: Box::new(e),
        };
        let style = &f.style;
        if style.emission_by.is_some()
            && !f.material.is_some_and(|m| m.kind == MaterialKind::Emissive)
        {
            return Err(RequestError::Invalid(format!(
                "{}: emission_by needs material = \"emissive\" for this file",
                what()
            )));
        }
        let raw = crate::load_raw(&f.input, report).map_err(in_file)?;
        let set = crate::style::apply(raw, style, report).map_err(in_file)?;
        let offset = points.len() as i64;
        let file_opacity = f.opacity;
        // From the first transparent file on, every point has an opacity (the files before
        // it were opaque). Testing `opacity.len() < points.len()` instead misses the first
        // file, whose `points.len()` is still 0.
        if file_opacity < 1.0 || !set.opacity.is_empty() || !opacity.is_empty() {
            opacity.resize(points.len(), 1.0);
            if set.opacity.is_empty() {
                opacity.resize(points.len() + set.len(), file_opacity);
            } else {
                opacity.extend(set.opacity.iter().map(|a| a * file_opacity));
            }
        }
        if !set.colors.is_empty() && colors.len() < points.len() {
            colors.resize(points.len(), default_color);
        }
        let (s, rot, t) = (f.transform.scale, f.transform.rotate, f.transform.translate);
        points.extend(set.points.iter().map(|p| {
            let c = [p.center.x, p.center.y, p.center.z].map(|v| v as f64 * s);
            let c = rot.map_or(c, |r| r.map(|r| r[0] * c[0] + r[1] * c[1] + r[2] * c[2]));
            let c = [0, 1, 2].map(|i| (c[i] + t[i]) as f32);
            Sphere::new(Vec3::from_array(c), (p.radius as f64 * s) as f32)
        }));
        parents.extend(set.parent.iter().map(|&p| {
            if p == NO_PARENT {
                -1
            } else {
                p as i64 + offset
            }
        }));
        if !set.colors.is_empty() {
            colors.extend_from_slice(&set.colors);
        } else if !colors.is_empty() {
            colors.resize(points.len(), default_color);
        }
        if slots.len() > 1 {
            // In range: checked against u16 above.
            material.resize(points.len(), slot_of_file[k] as u16);
        }
    }
    let set = TubeSet::new(points, &parents).map_err(|source| RequestError::Tubes {
        what: format!("{name}: merged tube set"),
        source,
    })?;
    let set = if material.is_empty() {
        set
    } else {
        set.with_materials(material)?
    };
    let mut tubes = if colors.is_empty() {
        set
    } else {
        colors.resize(set.len(), default_color);
        set.with_colors(colors)?
    };
    if !opacity.is_empty() {
        opacity.resize(tubes.len(), 1.0);
        tubes = tubes.with_opacity(opacity)?;
    }
    Ok(tubes)
}
