//! From a scene file to the same argument structs the flags fill, flags winning; and loading
//! its data files into one tube set.
//!
//! Merging: each file is loaded and styled on its own (its radius and colour ranges are its own),
//! then scaled, rotated and translated (`p' = R (s p) + t`, radii times `s`), and appended with
//! its predecessor indices offset by the points before it. Colour rules are evaluated in the
//! file's own frame, so `color_by = "direction"` keeps its anatomical meaning under a rotation.
//! Each file's points carry the id of its material (files with equal `material` keys share one),
//! and the shading settings get the list of those materials in id order; when every file agrees
//! there is one material and no ids at all, so such a scene renders exactly as one data file.

use anyhow::{Context, Result};
use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;
use std::time::Instant;

use super::schema::{DataToml, MaterialToml};
use super::SceneFile;
use crate::flags::{
    BenchArgs, CameraArgs, Explicit, MaterialArg, MaterialChoice, RenderArgs, Renderer,
    ShadingArgs, StyleArgs, ViewArgs,
};
use crate::job::Input;

/// Sets `dst` from the file unless the flag `id` was typed.
macro_rules! take {
    ($ex:expr, $id:literal, $dst:expr, $src:expr) => {
        if !$ex.has($id) {
            if let Some(v) = $src {
                $dst = v;
            }
        }
    };
}

impl SceneFile {
    /// The `[camera]` table and `[render] size`.
    pub fn apply_camera(&self, c: &mut CameraArgs, ex: &Explicit) {
        let f = &self.camera;
        take!(ex, "size", c.size, self.render.size.map(|s| s.0));
        take!(ex, "camera_pos", c.camera_pos, f.pos.map(|v| Some(v.0)));
        take!(
            ex,
            "camera_target",
            c.camera_target,
            f.target.map(|v| Some(v.0))
        );
        take!(ex, "camera_up", c.camera_up, f.up.map(|v| v.0));
        take!(ex, "fovy", c.fovy, f.fovy.map(|v| v.0 as f64));
        take!(ex, "view", c.view, f.view.map(|v| v.0));
        take!(ex, "camera_preset", c.camera_preset, f.preset);
        take!(ex, "orbit", c.orbit, f.orbit.map(|v| v.0 as f64));
        take!(
            ex,
            "elevation",
            c.elevation,
            f.elevation.map(|v| v.0 as f64)
        );
    }

    /// The scene's material list and each data file's index into it. Files whose `material`
    /// keys agree share an entry (the key's `color` aside: that is the file's colour, not part
    /// of the material), so a scene whose files all agree has one material and stores no ids.
    fn material_slots(&self) -> (Vec<Option<MaterialToml>>, Vec<usize>) {
        let mut list: Vec<Option<MaterialToml>> = Vec::new();
        let of_file = self
            .files
            .iter()
            .map(|f| {
                let m = f.entry.material.map(|m| MaterialToml { color: None, ..m });
                list.iter().position(|x| *x == m).unwrap_or_else(|| {
                    list.push(m);
                    list.len() - 1
                })
            })
            .collect();
        (list, of_file)
    }

    /// The `[render]` table's shading keys, and the data files' materials.
    pub fn apply_shading(&self, s: &mut ShadingArgs, ex: &Explicit) {
        let r = &self.render;
        take!(ex, "renderer", s.renderer, r.renderer);
        take!(ex, "spp", s.spp, r.spp.map(|v| Some(v.0)));
        take!(
            ex,
            "time_limit",
            s.time_limit,
            r.time_limit.map(|v| Some(v.0 as f64))
        );
        take!(ex, "seed", s.seed, r.seed);
        take!(ex, "max_depth", s.max_depth, r.max_depth.map(|v| v.0));
        take!(ex, "ao_samples", s.ao_samples, r.ao_samples.map(|v| v.0));
        take!(ex, "transparency", s.transparency, r.transparency);
        take!(
            ex,
            "ao_distance",
            s.ao_distance,
            r.ao_distance.map(|v| Some(v.0))
        );
        match self.material_slots().0.as_slice() {
            // One material: the flags' single material, as for a plain data file.
            [one] => {
                if let Some(m) = one {
                    take!(ex, "material", s.material, Some(m.kind));
                    take!(ex, "roughness", s.roughness, m.roughness);
                    take!(ex, "emission", s.emission, m.emission);
                }
            }
            // A file without the key takes the flags' material (diffuse by default); a typed
            // flag replaces its key in every file, as style flags do.
            slots => {
                s.file_materials = slots
                    .iter()
                    .map(|m| {
                        let mut c = MaterialChoice {
                            kind: s.material,
                            roughness: s.roughness,
                            emission: s.emission,
                        };
                        if let Some(m) = m {
                            take!(ex, "material", c.kind, Some(m.kind));
                            take!(ex, "roughness", c.roughness, m.roughness);
                            take!(ex, "emission", c.emission, m.emission);
                        }
                        c
                    })
                    .collect();
            }
        }
        if !ex.has("light") {
            if let Some(l) = &r.lights {
                s.light = l.iter().map(|l| l.0.clone()).collect();
            }
        }
        // A file written for the path tracer still renders with another renderer from the
        // command line: its material and (for raycast) its lights are dropped, not errors.
        if s.renderer != Renderer::Pathtracer
            && !ex.has("material")
            && (s.material != MaterialArg::Diffuse
                || s.file_materials
                    .iter()
                    .any(|m| m.kind != MaterialArg::Diffuse))
        {
            eprintln!(
                "gtubes: note: {}: materials are used by the path tracer only",
                self.path.display()
            );
            s.material = MaterialArg::Diffuse;
            s.file_materials
                .iter_mut()
                .for_each(|m| m.kind = MaterialArg::Diffuse);
        }
        if s.renderer == Renderer::Raycast && !s.light.is_empty() && !ex.has("light") {
            eprintln!(
                "gtubes: note: {}: the ray caster uses an eye light; the scene's lights are unused",
                self.path.display()
            );
            s.light.clear();
        }
    }

    /// Everything `gtubes render` takes from the file.
    pub fn apply_render(&self, a: &mut RenderArgs) {
        let ex = a.explicit.clone();
        self.apply_camera(&mut a.camera, &ex);
        self.apply_shading(&mut a.shading, &ex);
        let r = &self.render;
        take!(ex, "exposure", a.exposure, r.exposure.map(|v| v.0));
        take!(ex, "tonemap", a.tonemap, r.tonemap);
        take!(
            ex,
            "background",
            a.background,
            r.background.map(|c| c.0.map(|v| v as f64))
        );
    }

    /// Everything `gtubes bench` takes from the file.
    pub fn apply_bench(&self, a: &mut BenchArgs) {
        let ex = a.explicit.clone();
        self.apply_camera(&mut a.camera, &ex);
        self.apply_shading(&mut a.shading, &ex);
    }

    /// Everything `gtubes view` takes from the file.
    pub fn apply_view(&self, a: &mut ViewArgs) {
        let ex = a.explicit.clone();
        self.apply_camera(&mut a.camera, &ex);
        take!(ex, "renderer", a.renderer, self.render.renderer);
        take!(ex, "transparency", a.transparency, self.render.transparency);
    }

    /// Loads, styles, transforms and merges every data file.
    pub fn load(&self, cli: &StyleArgs, ex: &Explicit) -> Result<Input> {
        let t0 = Instant::now();
        let default_color = gtubes_scene::SceneOptions::default().default_color;
        let (slots, slot_of_file) = self.material_slots();
        if slots.len() > usize::from(u16::MAX) + 1 {
            anyhow::bail!(
                "{}: {} different materials; at most {} are supported",
                self.path.display(),
                slots.len(),
                usize::from(u16::MAX) + 1
            );
        }
        let mut tubes = TubeSet::default();
        for (k, f) in self.files.iter().enumerate() {
            let e = &f.entry;
            let what = || format!("{}: {}", self.path.display(), f.label);
            let style = style_of(e, cli, ex);
            if style.emission_by.is_some()
                && !e
                    .material
                    .is_some_and(|m| m.kind == crate::flags::MaterialArg::Emissive)
            {
                anyhow::bail!(
                    "{}: emission_by needs material = \"emissive\" for this file",
                    what()
                );
            }
            let raw = crate::job::load_raw(&f.input).with_context(what)?;
            let mut set = crate::style::apply(raw, &style).with_context(what)?;
            // The file's `opacity` multiplies its `opacity_by` rule.
            let file_opacity = e.opacity.map_or(1.0, |o| o.0);
            if file_opacity < 1.0 {
                let opacity = if set.opacity().is_empty() {
                    vec![file_opacity; set.len()]
                } else {
                    set.opacity().iter().map(|a| a * file_opacity).collect()
                };
                set.set_opacity(opacity).with_context(what)?;
            }
            let (s, rot, t) = (
                e.scale.map_or(1.0, |v| v.0 as f64),
                e.rotate,
                e.translate.map_or([0.0; 3], |v| v.0),
            );
            set.map_points(|p| {
                let c = [p.center.x, p.center.y, p.center.z].map(|v| v as f64 * s);
                let c = rot.map_or(c, |r| r.apply(c));
                let c = [0, 1, 2].map(|i| (c[i] + t[i]) as f32);
                Sphere::new(Vec3::from_array(c), (p.radius as f64 * s) as f32)
            })
            .with_context(|| format!("{}: transform", what()))?;
            if slots.len() > 1 {
                // In range: checked against u16 above.
                set.set_materials(vec![slot_of_file[k] as u16; set.len()])
                    .with_context(what)?;
            }
            // Files without colours get the default colour once another file has some.
            tubes
                .append(set, default_color)
                .with_context(|| format!("{}: merged tube set", self.path.display()))?;
        }
        Ok(Input {
            tubes,
            load_s: t0.elapsed().as_secs_f64(),
        })
    }
}

/// The style of one data file: its keys, each replaced by the flag when that was typed.
fn style_of(e: &DataToml, cli: &StyleArgs, ex: &Explicit) -> StyleArgs {
    let mut s = StyleArgs {
        radius: e.radius.map(|v| v.0),
        radius_scale: e.radius_scale.map_or(1.0, |v| v.0),
        radius_by: e.radius_by.clone(),
        radius_range: e.radius_range.map(|v| v.0),
        color_by: e.color_by.clone(),
        colormap: e.colormap.clone().unwrap_or_else(|| cli.colormap.clone()),
        color_range: e.color_range.map(|v| v.0),
        // A material's colour is the file's colour unless a colour rule is given.
        color: e.color.map(|c| c.0).or(e.material.and_then(|m| m.color)),
        types: e.types.as_ref().map(|t| t.0.clone()),
        opacity_by: e.opacity_by.clone(),
        opacity_range: e.opacity_range.map(|v| v.0),
        opacity_tf: e
            .opacity_tf
            .as_ref()
            .map_or_else(|| cli.opacity_tf.clone(), |t| t.0.clone()),
        emission_by: e.emission_by.clone(),
        emission_range: e.emission_range.map(|v| v.0),
    };
    macro_rules! flag {
        ($($f:ident),*) => { $( if ex.has(stringify!($f)) { s.$f = cli.$f.clone(); } )* };
    }
    flag!(
        radius,
        radius_scale,
        radius_by,
        radius_range,
        color_by,
        colormap,
        color_range,
        color,
        types,
        opacity_by,
        opacity_range,
        opacity_tf,
        emission_by,
        emission_range
    );
    // A typed --radius or --color replaces the file's rule of the same kind.
    if ex.has("radius") {
        s.radius_by = None;
    }
    if ex.has("radius_by") && !ex.has("radius") {
        s.radius = None;
    }
    if ex.has("color") && !ex.has("color_by") {
        s.color_by = None;
    }
    s
}
