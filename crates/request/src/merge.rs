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
use gtubes_tubes::TubeSet;

use crate::{MaterialKind, Report, Request, RequestError};

/// Loads, styles, transforms and merges every data file of `req`.
pub(crate) fn merge(req: &Request, report: &impl Report) -> Result<TubeSet, RequestError> {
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
    let mut tubes = TubeSet::default();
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
        let raw = crate::sample::load_sampled(&f.input, style, report).map_err(in_file)?;
        let mut set = crate::style::apply(raw, style, report).map_err(in_file)?;
        let tubes_error = |what: String| move |source| RequestError::Tubes { what, source };
        // The file's `opacity` multiplies its `opacity_by` rule.
        let file_opacity = f.opacity;
        if file_opacity < 1.0 {
            let opacity = if set.opacity().is_empty() {
                vec![file_opacity; set.len()]
            } else {
                set.opacity().iter().map(|a| a * file_opacity).collect()
            };
            set.set_opacity(opacity).map_err(tubes_error(what()))?;
        }
        let (s, rot, t) = (f.transform.scale, f.transform.rotate, f.transform.translate);
        set.map_points(|p| {
            let c = [p.center.x, p.center.y, p.center.z].map(|v| v as f64 * s);
            let c = rot.map_or(c, |r| r.map(|r| r[0] * c[0] + r[1] * c[1] + r[2] * c[2]));
            let c = [0, 1, 2].map(|i| (c[i] + t[i]) as f32);
            Sphere::new(Vec3::from_array(c), (p.radius as f64 * s) as f32)
        })
        .map_err(tubes_error(format!("{}: transform", what())))?;
        if slots.len() > 1 {
            // In range: checked against u16 above.
            set.set_materials(vec![slot_of_file[k] as u16; set.len()])
                .map_err(tubes_error(what()))?;
        }
        // Files without colours get the default colour once another file has some.
        tubes
            .append(set, default_color)
            .map_err(tubes_error(format!("{name}: merged tube set")))?;
    }
    Ok(tubes)
}
