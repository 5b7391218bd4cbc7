//! Value parsers: text as typed on the command line or written in a scene file, checked and
//! turned into typed values. Each returns the message without the flag or key, which the front
//! end adds (clap names the flag, the scene file its line and key).

/// A light as written; the gradient sky's up axis is the camera's, known only later.
#[derive(Clone, Debug, PartialEq)]
pub enum LightSpec {
    /// A light complete as given.
    Light(gtubes_render::Light),
    /// `sky:gradient[:SCALE]`, oriented by the camera's up when the settings are made.
    GradientSky(f32),
}

pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, got `{s}`"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{v}` is not a pixel count in `{s}`"))
    };
    let (w, h) = (p(w)?, p(h)?);
    if w == 0 || h == 0 || w > 65536 || h > 65536 {
        return Err(format!(
            "image size {w}x{h} must be between 1x1 and 65536x65536"
        ));
    }
    Ok((w, h))
}

pub fn parse_positive(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number")),
    }
}

pub fn parse_positive_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of seconds")),
    }
}

pub fn parse_non_negative(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a number >= 0")),
    }
}

pub fn parse_unit(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("`{s}` is not a number in [0, 1]")),
    }
}

pub fn parse_finite_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

pub fn parse_finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

/// A power: one number (grey) or R,G,B, every component finite and >= 0.
pub fn parse_power(s: &str, what: &str) -> Result<gtubes_math::Vec3, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{what} `{s}` is not a number or R,G,B"))?;
    if v.iter().any(|c| !c.is_finite() || *c < 0.0) {
        return Err(format!("{what} `{s}` must be finite and >= 0"));
    }
    match v[..] {
        [g] => Ok(gtubes_math::Vec3::splat(g)),
        [r, g, b] => Ok(gtubes_math::Vec3::new(r, g, b)),
        _ => Err(format!("{what} `{s}` is not a number or R,G,B")),
    }
}

pub fn parse_light(spec: &str) -> Result<LightSpec, String> {
    use gtubes_math::Vec3;
    use gtubes_render::{light::cos_of_degrees, Light, Sky};
    let v3 = |t: &str| parse_vec3(t).map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
    let parts: Vec<&str> = spec.split(':').collect();
    let light = match parts[..] {
        ["dir", d, ref rest @ ..] if rest.len() <= 2 => {
            let d = v3(d)?;
            if d.length() == 0.0 {
                return Err(format!("`{spec}`: the direction must not be zero"));
            }
            let e = match rest.first() {
                Some(e) => parse_power(e, "irradiance")?,
                None => Vec3::splat(3.0),
            };
            let deg = match rest.get(1) {
                Some(a) => match a.trim().parse::<f32>() {
                    Ok(a) if (0.0..=45.0).contains(&a) => a,
                    _ => {
                        return Err(format!(
                            "`{spec}`: angular radius `{a}` must be 0..45 degrees"
                        ))
                    }
                },
                None => 0.0,
            };
            Light::Directional {
                dir: d.normalize(),
                irradiance: e,
                cos_max: if deg == 0.0 { 1.0 } else { cos_of_degrees(deg) },
            }
        }
        ["point", p, i] => Light::Point {
            position: v3(p)?,
            intensity: parse_power(i, "intensity")?,
        },
        ["sphere", c, r, l] => Light::Sphere {
            center: v3(c)?,
            radius: parse_positive(r).map_err(|e| format!("`{spec}`: radius {e}"))?,
            radiance: parse_power(l, "radiance")?,
        },
        ["sky", "uniform"] => Light::Sky(Sky::Uniform(Vec3::ONE)),
        ["sky", "uniform", l] | ["ambient", l] => {
            Light::Sky(Sky::Uniform(parse_power(l, "radiance")?))
        }
        ["sky", "gradient"] => return Ok(LightSpec::GradientSky(1.0)),
        ["sky", "gradient", k] => {
            return parse_non_negative(k)
                .map(LightSpec::GradientSky)
                .map_err(|e| format!("`{spec}`: {e}"))
        }
        _ => {
            return Err(format!(
                "`{spec}` is not a light: expected dir:X,Y,Z[:E[:DEG]], point:X,Y,Z:I, \
                 sphere:X,Y,Z:RADIUS:L, sky:uniform[:L], sky:gradient[:SCALE] or ambient:L"
            ))
        }
    };
    Ok(LightSpec::Light(light))
}

/// Checked where it enters, not only where `opacity_by` uses it: a bad transfer function
/// without `opacity_by` (or a typo beside one that fails for another reason) must not pass
/// silently.
pub fn parse_opacity_tf(s: &str) -> Result<String, String> {
    match gtubes_style::TransferFunction::parse(s) {
        Ok(_) => Ok(s.to_string()),
        Err(gtubes_style::StyleError::TransferFunction(m)) => Err(m),
        Err(e) => Err(e.to_string()),
    }
}

pub fn parse_range(s: &str) -> Result<[f32; 2], String> {
    parse_min_max(s, |v| v.parse::<f32>().ok().filter(|x| x.is_finite()))
}

/// `MIN,MAX` with MIN < MAX, each read by `finite` (which returns `None` for anything that is
/// not a finite number of its type): the one rule behind [`parse_range`] and the volume's
/// f64 `--volume-range`.
pub(crate) fn parse_min_max<T: PartialOrd + Copy>(
    s: &str,
    finite: impl Fn(&str) -> Option<T>,
) -> Result<[T; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected MIN,MAX, got `{s}`"))?;
    let p =
        |v: &str| finite(v.trim()).ok_or_else(|| format!("`{v}` is not a finite number in `{s}`"));
    let (a, b) = (p(a)?, p(b)?);
    if a >= b {
        return Err(format!("`{s}`: MIN must be below MAX"));
    }
    Ok([a, b])
}

pub fn parse_unit_rgb(s: &str) -> Result<[f32; 3], String> {
    let v = parse_vec3(s)?;
    if v.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(format!("`{s}`: colour components must lie in [0, 1]"));
    }
    Ok(v.map(|c| c as f32))
}

pub fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<&str> = s.split(',').collect();
    if v.len() != 3 {
        return Err(format!("expected X,Y,Z, got `{s}`"));
    }
    let mut out = [0.0; 3];
    for (o, t) in out.iter_mut().zip(&v) {
        *o = t
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("`{t}` is not a number in `{s}`"))?;
        if !o.is_finite() {
            return Err(format!("`{t}` is not finite in `{s}`"));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_in_f32_and_f64() {
        assert_eq!(parse_range("0,1.5"), Ok([0.0, 1.5]));
        assert_eq!(parse_range("2"), Err("expected MIN,MAX, got `2`".into()));
        assert_eq!(
            parse_range("1,1"),
            Err("`1,1`: MIN must be below MAX".into())
        );
        // 1e300 is finite in f64 but not in f32.
        assert_eq!(
            parse_range("0,1e300"),
            Err("`1e300` is not a finite number in `0,1e300`".into())
        );
        assert_eq!(
            crate::volume::parse_volume_range("0, 1e300"),
            Ok([0.0, 1e300])
        );
        assert_eq!(
            crate::volume::parse_volume_range("nan,1"),
            Err("`nan` is not a finite number in `nan,1`".into())
        );
    }

    #[test]
    fn sizes_and_vectors() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert!(parse_size("640").is_err());
        assert!(parse_size("0x10").is_err());
        assert_eq!(parse_vec3("1,-2,3.5"), Ok([1.0, -2.0, 3.5]));
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,nan,2").is_err());
        assert_eq!(parse_range("0.1,2"), Ok([0.1, 2.0]));
        assert!(parse_range("2,1").is_err());
        assert!(parse_positive("0").is_err() && parse_positive("-1").is_err());
        assert!(parse_unit_rgb("1,0.5,2").is_err());
    }

    #[test]
    fn lights() {
        use gtubes_render::{Light, Sky};
        let LightSpec::Light(Light::Directional {
            dir,
            irradiance,
            cos_max,
        }) = parse_light("dir:0,-2,0:2:1").unwrap()
        else {
            panic!()
        };
        assert_eq!((dir.y, irradiance.x), (-1.0, 2.0));
        assert!(cos_max < 1.0);
        assert!(matches!(
            parse_light("point:1,2,3:0.5,1,1"),
            Ok(LightSpec::Light(Light::Point { .. }))
        ));
        assert!(matches!(
            parse_light("sphere:0,0,0:2:5"),
            Ok(LightSpec::Light(Light::Sphere { .. }))
        ));
        assert_eq!(
            parse_light("ambient:0.3"),
            Ok(LightSpec::Light(Light::Sky(Sky::Uniform(
                gtubes_math::Vec3::splat(0.3)
            ))))
        );
        assert_eq!(
            parse_light("sky:gradient:2"),
            Ok(LightSpec::GradientSky(2.0))
        );
        for bad in [
            "dir:0,0,0",
            "dir:1,0",
            "point:1,2,3",
            "sphere:0,0,0:-1:2",
            "sky:cloudy",
            "dir:0,1,0:-1",
            "dir:0,1,0:1:90",
            "spot:1",
        ] {
            assert!(parse_light(bad).is_err(), "{bad}");
        }
    }
}

/// A `--view`: the direction from the data towards the eye, and for a named view the up
/// vector that goes with it (used unless an up vector is given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewDir {
    /// From the target towards the eye; not zero.
    pub dir: [f64; 3],
    /// The named view's up vector; `None` for a vector.
    pub up: Option<[f64; 3]>,
}

/// The named views of tractography's RAS+ frame (x right, y anterior, z superior, in mm): the
/// side the eye is on, its up vector, and what the name means. Axial and coronal follow the
/// neurological convention (the subject's right on the image's right, as mrview shows them by
/// default); `inferior` and `anterior` are their radiological opposites.
pub const NAMED_VIEWS: [(&str, [f64; 3], [f64; 3], &str); 9] = [
    (
        "axial",
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        "from superior, anterior up (= superior)",
    ),
    (
        "superior",
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        "from above, anterior up",
    ),
    (
        "inferior",
        [0.0, 0.0, -1.0],
        [0.0, 1.0, 0.0],
        "from below, anterior up (radiological)",
    ),
    (
        "sagittal",
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        "from the left, superior up (= left)",
    ),
    (
        "left",
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        "from the left, superior up, anterior on the left",
    ),
    (
        "right",
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        "from the right, superior up, anterior on the right",
    ),
    (
        "coronal",
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        "from posterior, superior up (= posterior)",
    ),
    (
        "posterior",
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        "from behind, superior up",
    ),
    (
        "anterior",
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        "from the front, superior up (radiological)",
    ),
];

/// `X,Y,Z` (not zero) or one of [`NAMED_VIEWS`].
pub fn parse_view(s: &str) -> Result<ViewDir, String> {
    let name = s.trim().to_ascii_lowercase();
    if let Some((_, dir, up, _)) = NAMED_VIEWS.iter().find(|v| v.0 == name) {
        return Ok(ViewDir {
            dir: *dir,
            up: Some(*up),
        });
    }
    if !name.contains(',') && name.chars().any(|c| c.is_ascii_alphabetic()) {
        let names: Vec<&str> = NAMED_VIEWS.iter().map(|v| v.0).collect();
        return Err(format!(
            "`{s}` is not a view: expected X,Y,Z or one of {}",
            names.join(", ")
        ));
    }
    let dir = parse_vec3(s)?;
    if dir.iter().all(|&v| v == 0.0) {
        return Err(format!("`{s}`: the view direction must not be zero"));
    }
    Ok(ViewDir { dir, up: None })
}

/// A minimum width in pixels for `--min-pixel-width`: a number >= 0 (0: off), at most 1000.
pub fn parse_pixel_width(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if (0.0..=1000.0).contains(&v) => Ok(v),
        _ => Err(format!("`{s}` is not a width in pixels in [0, 1000]")),
    }
}
