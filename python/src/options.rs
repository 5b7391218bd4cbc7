//! Keyword arguments as the command line's flags: the same names (`color_by=` is
//! `--color-by`), the same value parsers (`gtubes_request::value`), the same typed overrides.
//! A value is turned into the text the flag would take (`0.5`, `(1, 0, 0)` → `1,0,0`,
//! `(800, 600)` → `800x600`) and parsed by the flag's parser, so Python and the CLI accept and
//! refuse the same values with the same messages (prefixed by the keyword's name).

use gtubes_request::value::{self, parse_light};
use gtubes_request::{MaterialKind, Overrides, Renderer, StyleOverrides, TransparencyMode};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

use crate::error;

/// Style keywords (`Scene(...)`, `load(...)`): the flags of the CLI's style group, plus
/// `opacity` (the data's opacity, a scene file's per-file `opacity`).
pub const STYLE: &[&str] = &[
    "radius",
    "radius_scale",
    "radius_by",
    "radius_range",
    "color_by",
    "colormap",
    "color_range",
    "color",
    "types",
    "opacity_by",
    "opacity_range",
    "opacity_tf",
    "emission_by",
    "emission_range",
    "opacity",
];

/// Render keywords (`Scene.render(...)`, and as defaults in `Scene(...)`).
pub const RENDER: &[&str] = &[
    "renderer",
    "spp",
    "time_limit",
    "seed",
    "max_depth",
    "material",
    "roughness",
    "emission",
    "light",
    "ao_samples",
    "ao_distance",
    "opacity",
    "transparency",
    "background",
    "min_pixel_width",
    "threads",
];

/// The keyword names, for documentation and tests: `{"style": [...], "render": [...]}`.
#[pyfunction]
pub fn option_names(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("style", STYLE.to_vec())?;
    d.set_item("render", RENDER.to_vec())?;
    Ok(d)
}

/// What the keywords asked for.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// The style flags.
    pub style: StyleOverrides,
    /// `opacity=` of the data (style keywords only).
    pub data_opacity: Option<f32>,
    /// The render flags (its `style` is left empty: see `style`).
    pub render: Overrides,
    /// The render keywords given, by field name (for `gtubes_request::check_used`).
    pub given: Vec<String>,
    /// Worker threads; `None`: all cores.
    pub threads: Option<usize>,
}

/// Which keywords a call takes.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Accept {
    /// Style keywords only (`load`).
    Style,
    /// Style keywords, and render keywords as defaults (`Scene`); `opacity` is the data's.
    StyleAndRender,
    /// Render keywords only (`Scene.render` and the AOVs); `opacity` is render-wide.
    Render,
}

/// The flag's text for a keyword's value.
fn text(key: &str, v: &Bound<'_, PyAny>) -> PyResult<String> {
    if v.is_instance_of::<PyBool>() {
        return Err(error::value(format!("{key}: expected a value, got a bool")));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return s.extract::<String>();
    }
    // Sequences (tuples, lists, 1-d arrays) become `a,b,c`; scalars (Python or numpy) their
    // shortest text.
    if let Ok(items) = v.try_iter() {
        let parts: PyResult<Vec<String>> = items
            .map(|x| x.and_then(|x| x.str()?.extract::<String>()))
            .collect();
        return Ok(parts?.join(","));
    }
    v.str()?.extract::<String>()
}

fn parsed<T>(key: &str, r: Result<T, String>) -> PyResult<T> {
    r.map_err(|m| error::value(format!("{key}={m}")))
}

fn uint(key: &str, s: &str, lo: u64, hi: u64) -> PyResult<u64> {
    match s.trim().parse::<u64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(error::value(format!(
            "{key}: `{s}` is not a whole number in {lo}..={hi}"
        ))),
    }
}

fn choice<T: Copy>(key: &str, s: &str, names: &[(&str, T)]) -> PyResult<T> {
    let l = s.trim().to_ascii_lowercase();
    names
        .iter()
        .find(|(n, _)| *n == l)
        .map(|x| x.1)
        .ok_or_else(|| {
            let all: Vec<&str> = names.iter().map(|x| x.0).collect();
            error::value(format!("{key}: `{s}` is not one of {}", all.join(", ")))
        })
}

/// A renderer by name.
pub fn renderer(s: &str) -> PyResult<Renderer> {
    choice(
        "renderer",
        s,
        &[
            ("raycast", Renderer::Raycast),
            ("scivis", Renderer::Scivis),
            ("pathtracer", Renderer::Pathtracer),
        ],
    )
}

/// Parses `kwargs`; an unknown keyword, or one of the wrong kind for this call, is a
/// `TypeError` naming the keywords it takes.
pub fn parse(kwargs: Option<&Bound<'_, PyDict>>, accept: Accept) -> PyResult<Options> {
    let mut o = Options::default();
    let Some(kwargs) = kwargs else {
        return Ok(o);
    };
    for (k, v) in kwargs.iter() {
        let key: String = k.extract()?;
        let key = key.as_str();
        let style_ok = accept != Accept::Render && STYLE.contains(&key);
        let render_ok = accept != Accept::Style && RENDER.contains(&key);
        if !style_ok && !render_ok {
            let mut names: Vec<&str> = Vec::new();
            if accept != Accept::Render {
                names.extend(STYLE);
            }
            if accept != Accept::Style {
                for n in RENDER {
                    if !names.contains(n) {
                        names.push(n);
                    }
                }
            }
            let hint = if accept == Accept::Render && STYLE.contains(&key) {
                " (style options go to gtubes.Scene(...))"
            } else {
                ""
            };
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "unexpected keyword argument `{key}`{hint}; the keywords are: {}",
                names.join(", ")
            )));
        }
        if v.is_none() {
            continue;
        }
        if key == "light" {
            let specs: Vec<String> = if let Ok(s) = v.cast::<PyString>() {
                vec![s.extract::<String>()?]
            } else {
                v.extract()?
            };
            let lights: PyResult<Vec<_>> =
                specs.iter().map(|s| parsed(key, parse_light(s))).collect();
            o.render.lights = Some(lights?);
            o.given.push(key.into());
            continue;
        }
        let mut t = text(key, &v)?;
        if key == "background" && t.starts_with('#') {
            t = hex(key, &t)?;
        }
        if key == "color" && t.starts_with('#') {
            t = hex(key, &t)?;
        }
        let s = &mut o.style;
        if style_ok {
            match key {
                "radius" => s.radius = Some(parsed(key, value::parse_positive(&t))?),
                "radius_scale" => s.radius_scale = Some(parsed(key, value::parse_positive(&t))?),
                "radius_by" => s.radius_by = Some(t),
                "radius_range" => s.radius_range = Some(parsed(key, value::parse_range(&t))?),
                "color_by" => s.color_by = Some(t),
                "colormap" => s.colormap = Some(t),
                "color_range" => s.color_range = Some(parsed(key, value::parse_range(&t))?),
                "color" => s.color = Some(parsed(key, value::parse_unit_rgb(&t))?),
                "types" => s.types = Some(t),
                "opacity_by" => s.opacity_by = Some(t),
                "opacity_range" => s.opacity_range = Some(parsed(key, value::parse_range(&t))?),
                "opacity_tf" => s.opacity_tf = Some(parsed(key, value::parse_opacity_tf(&t))?),
                "emission_by" => s.emission_by = Some(t),
                "emission_range" => s.emission_range = Some(parsed(key, value::parse_range(&t))?),
                "opacity" => o.data_opacity = Some(parsed(key, value::parse_unit(&t))?),
                _ => unreachable!("every style keyword is matched"),
            }
            continue;
        }
        let r = &mut o.render;
        match key {
            "renderer" => r.renderer = Some(renderer(&t)?),
            "spp" => r.spp = Some(uint(key, &t, 1, 1_000_000)? as u32),
            "time_limit" => r.time_limit = Some(parsed(key, value::parse_positive_f64(&t))?),
            "seed" => r.seed = Some(uint(key, &t, 0, u64::MAX)?),
            "max_depth" => r.max_depth = Some(uint(key, &t, 1, 100_000)? as u32),
            "material" => {
                r.material = Some(choice(
                    key,
                    &t,
                    &[
                        ("diffuse", MaterialKind::Diffuse),
                        ("metal", MaterialKind::Metal),
                        ("plastic", MaterialKind::Plastic),
                        ("glass", MaterialKind::Glass),
                        ("emissive", MaterialKind::Emissive),
                    ],
                )?)
            }
            "roughness" => r.roughness = Some(parsed(key, value::parse_unit(&t))?),
            "emission" => r.emission = Some(parsed(key, value::parse_non_negative(&t))?),
            "ao_samples" => r.ao_samples = Some(uint(key, &t, 0, 4096)? as u32),
            "ao_distance" => r.ao_distance = Some(parsed(key, value::parse_positive(&t))?),
            "opacity" => r.opacity = Some(parsed(key, value::parse_unit(&t))?),
            "transparency" => {
                r.transparency = Some(choice(
                    key,
                    &t,
                    &[
                        ("auto", TransparencyMode::Auto),
                        ("exact", TransparencyMode::Exact),
                        ("csg", TransparencyMode::Csg),
                        ("off", TransparencyMode::Off),
                    ],
                )?)
            }
            "background" => {
                let c = parsed(key, value::parse_vec3(&t))?;
                r.background = Some(c.map(|v| v as f32));
            }
            "min_pixel_width" => {
                r.min_pixel_width = Some(parsed(key, value::parse_pixel_width(&t))?)
            }
            "threads" => o.threads = Some(uint(key, &t, 1, 4096)? as usize),
            _ => unreachable!("every render keyword is matched"),
        }
        o.given.push(key.into());
    }
    Ok(o)
}

/// `#rrggbb` (sRGB, as colour pickers give it) as linear `R,G,B` text.
fn hex(key: &str, s: &str) -> PyResult<String> {
    let h = &s[1..];
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(error::value(format!(
            "{key}: `{s}` is not a #rrggbb colour"
        )));
    }
    let c: Vec<String> = (0..3)
        .map(|i| {
            let b = u8::from_str_radix(&h[2 * i..2 * i + 2], 16).expect("checked hex digits");
            gtubes_math::srgb::srgb8_to_linear(b).to_string()
        })
        .collect();
    Ok(c.join(","))
}
