//! `gtubes.Tubes`: control points from numpy arrays, validated by `gtubes-tubes`, or a file
//! loaded by the CLI's reader (`gtubes.load`).
//!
//! Memory: the points and radii are read straight from the arrays' buffers (float32 or
//! float64, any strides) into the one `Vec<Sphere>` the tube set keeps: that is the one copy.
//! Predecessors are borrowed when the array is contiguous int64, converted once otherwise. No
//! per-point Python object is made anywhere.

use std::sync::Arc;

use gtubes_formats::{Attribute, Loaded, Per};
use gtubes_math::{Sphere, Vec3};
use gtubes_request::{Quiet, Request, StyleOverrides};
use gtubes_tubes::TubeSet;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::error;
use crate::options::{self, Accept};

/// Where a `Tubes` came from.
#[derive(Clone, Debug)]
pub enum Source {
    /// numpy arrays.
    Arrays,
    /// A data file, by path.
    File(String),
    /// A scene file: its request (re-loaded by `Scene`, as the CLI does, with the overrides).
    SceneFile(String, Box<Request>),
}

/// Validated control points (spheres with a predecessor each: -1 starts a line or tree) with
/// optional per-point colours, opacity and named attributes.
///
/// ``Tubes(points, radii, parents, colors=None, attributes=None, opacity=None)``
///
/// - ``points``: (N, 3) float32 or float64 (other real dtypes are converted).
/// - ``radii``: (N,) or a scalar, >= 0.
/// - ``parents``: (N,) integers; -1 starts a line or a tree; a float array (even -1.0) is
///   refused, because a cast would hide values such as -1.5.
/// - ``colors``: (N, 3) linear RGB floats in [0, 1], or uint8 sRGB; (N, 4) adds opacity.
/// - ``attributes``: ``{"name": array}``, (N,) or (N, k) per point, or one row per line
///   (tree); ``color_by=``, ``radius_by=`` and ``opacity_by=`` of ``Scene`` read them.
/// - ``opacity``: a scalar in [0, 1] (the whole set) or (N,) per point.
/// - ``types``: (N,) integer SWC types (soma 1, axon 2, basal 3, apical 4, ...), for
///   ``color_by="type"`` and ``types=``.
///
/// Errors raise ``ValueError`` naming the point and the problem (NaN, negative radius,
/// predecessor out of range, a cycle).
#[pyclass(frozen, module = "gtubes._gtubes")]
pub struct Tubes {
    pub loaded: Arc<Loaded>,
    /// Style keywords given to `load` (defaults for `Scene`).
    pub style: StyleOverrides,
    /// The data's opacity (scalar `opacity=`).
    pub opacity: Option<f32>,
    pub source: Source,
}

impl Tubes {
    /// How messages name it.
    pub fn label(&self) -> String {
        match &self.source {
            Source::Arrays => "<arrays>".into(),
            Source::File(p) | Source::SceneFile(p, _) => p.clone(),
        }
    }
}

fn np<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyModule>> {
    py.import("numpy")
}

/// `obj` as a numpy array (no copy when it is one).
fn asarray<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    np(py)?.call_method1("asarray", (obj,))
}

fn kind(a: &Bound<'_, PyAny>) -> PyResult<String> {
    a.getattr("dtype")?.getattr("kind")?.extract()
}

fn shape(a: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    a.getattr("shape")?.extract()
}

/// `a` itself when its items are aligned, else an aligned copy (a memory-mapped TRX member
/// inside a zip can start at any byte; the numpy crate reads aligned arrays only).
fn aligned<'py>(py: Python<'py>, a: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    if a.getattr("flags")?.getattr("aligned")?.extract::<bool>()? {
        return Ok(a);
    }
    let kw = PyDict::new(py);
    kw.set_item("requirements", "A")?;
    np(py)?.call_method("require", (a,), Some(&kw))
}

/// A real array as float32 or float64 (converted once from other dtypes), aligned.
fn real<'py>(py: Python<'py>, name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let a = aligned(py, asarray(py, obj)?)?;
    match kind(&a)?.as_str() {
        "f" => {
            let size: usize = a.getattr("dtype")?.getattr("itemsize")?.extract()?;
            if size == 4 || size == 8 {
                Ok(a)
            } else {
                a.call_method1("astype", ("float64",))
            }
        }
        "i" | "u" => a.call_method1("astype", ("float64",)),
        k => Err(error::value(format!(
            "{name}: expected real numbers, got an array of dtype kind `{k}` ({})",
            a.getattr("dtype")?.str()?
        ))),
    }
}

/// Reads value `(i, j)` of a 2-d float32/float64 array through a callback, for any strides.
fn for_each_row<'py>(
    a: &Bound<'py, PyAny>,
    cols: usize,
    mut f: impl FnMut(usize, &[f64]),
) -> PyResult<()> {
    let mut row = vec![0f64; cols];
    if let Ok(arr) = a.cast::<PyArray2<f32>>() {
        let ro = arr.readonly();
        let v = ro.as_array();
        for (i, r) in v.outer_iter().enumerate() {
            for (o, x) in row.iter_mut().zip(r.iter()) {
                *o = *x as f64;
            }
            f(i, &row);
        }
    } else {
        let arr = a.cast::<PyArray2<f64>>()?;
        let ro = arr.readonly();
        let v = ro.as_array();
        for (i, r) in v.outer_iter().enumerate() {
            for (o, x) in row.iter_mut().zip(r.iter()) {
                *o = *x;
            }
            f(i, &row);
        }
    }
    Ok(())
}

/// Calls `f(i, value)` for each value of a 1-d float32/float64 array, for any strides.
fn for_each_value(a: &Bound<'_, PyAny>, mut f: impl FnMut(usize, f64)) -> PyResult<()> {
    if let Ok(arr) = a.cast::<PyArray1<f32>>() {
        let ro = arr.readonly();
        ro.as_array()
            .iter()
            .enumerate()
            .for_each(|(i, &v)| f(i, v as f64));
    } else {
        let arr = a.cast::<PyArray1<f64>>()?;
        let ro = arr.readonly();
        ro.as_array().iter().enumerate().for_each(|(i, &v)| f(i, v));
    }
    Ok(())
}

/// A 1-d real array as f32 values.
fn vector<'py>(py: Python<'py>, name: &str, obj: &Bound<'py, PyAny>) -> PyResult<Vec<f32>> {
    let a = real(py, name, obj)?;
    let s = shape(&a)?;
    if s.len() != 1 {
        return Err(error::value(format!(
            "{name}: expected a 1-d array, got shape {s:?}"
        )));
    }
    let mut v = Vec::with_capacity(s[0]);
    for_each_value(&a, |_, x| v.push(x as f32))?;
    Ok(v)
}

/// Spheres from (N, 3) points and radii (a scalar or (N,)): the one copy.
fn spheres<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    radii: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Vec<Sphere>, bool)> {
    let p = real(py, "points", points)?;
    let s = shape(&p)?;
    if s.len() != 2 || s[1] != 3 {
        return Err(error::value(format!(
            "points: expected shape (N, 3), got {s:?}"
        )));
    }
    let n = s[0];
    gtubes_tubes::check_point_count(n as u64).map_err(error::tubes)?;
    let mut out = Vec::with_capacity(n);
    for_each_row(&p, 3, |_, r| {
        out.push(Sphere::new(
            Vec3::new(r[0] as f32, r[1] as f32, r[2] as f32),
            0.0,
        ))
    })?;
    let Some(radii) = radii.filter(|r| !r.is_none()) else {
        return Ok((out, true));
    };
    let r = real(py, "radii", radii)?;
    let rs = shape(&r)?;
    if rs.is_empty() {
        let v: f64 = r.call_method0("item")?.extract()?;
        out.iter_mut().for_each(|p| p.radius = v as f32);
    } else {
        if rs.len() != 1 || rs[0] != n {
            return Err(error::value(format!(
                "radii: expected a scalar or shape ({n},), got {rs:?}"
            )));
        }
        for_each_value(&r, |i, v| out[i].radius = v as f32)?;
    }
    Ok((out, false))
}

/// Predecessors: integers only (a float array is refused, naming its first non-integer value).
fn parents<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    n: usize,
) -> PyResult<PyReadonlyArray1<'py, i64>> {
    let a = asarray(py, obj)?;
    let k = kind(&a)?;
    if k != "i" && k != "u" {
        let mut msg = format!(
            "parents: expected an integer array, got dtype {}",
            a.getattr("dtype")?.str()?
        );
        if k == "f" {
            // Name the first value that is not a whole number, if any.
            let flat = a.call_method1("reshape", (-1,))?;
            let bad = np(py)?.call_method1(
                "flatnonzero",
                (flat.call_method1("__ne__", (np(py)?.call_method1("round", (&flat,))?,))?,),
            )?;
            let first: Vec<usize> = bad
                .call_method1("__getitem__", (pyo3::types::PySlice::new(py, 0, 1, 1),))?
                .extract()?;
            if let Some(&i) = first.first() {
                let v: f64 = flat.call_method1("__getitem__", (i,))?.extract()?;
                msg.push_str(&format!(" (point {i}: {v} is not an index)"));
            }
            msg.push_str("; pass integers (e.g. parents.astype(int)) with -1 for a root");
        }
        return Err(error::value(msg));
    }
    let s = shape(&a)?;
    if s.len() != 1 || s[0] != n {
        return Err(error::value(format!(
            "parents: expected shape ({n},), got {s:?}"
        )));
    }
    if k == "u" {
        let size: usize = a.getattr("dtype")?.getattr("itemsize")?.extract()?;
        if size == 8 {
            // uint64 beyond i64::MAX would wrap: refuse those by value first.
            let big = np(py)?.call_method1(
                "flatnonzero",
                (a.call_method1("__gt__", (i64::MAX as u64,))?,),
            )?;
            let big: Vec<usize> = big.extract()?;
            if let Some(&i) = big.first() {
                return Err(error::value(format!(
                    "point {i}: predecessor is out of range (there are {n} points)"
                )));
            }
        }
    }
    // No copy when it is aligned contiguous int64 already.
    let kw = PyDict::new(py);
    kw.set_item("dtype", "int64")?;
    kw.set_item("requirements", "CA")?;
    let a = np(py)?.call_method("require", (a,), Some(&kw))?;
    a.extract()
}

/// Linear RGB per point, and the opacity of a 4th column.
type Colors = (Vec<[f32; 3]>, Option<Vec<f32>>);

/// Colours: (N, 3|4) floats (linear) or uint8 (sRGB); a 4th column is opacity.
fn colors<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, n: usize) -> PyResult<Colors> {
    let a = asarray(py, obj)?;
    let s = shape(&a)?;
    if s.len() != 2 || s[0] != n || !(s[1] == 3 || s[1] == 4) {
        return Err(error::value(format!(
            "colors: expected shape ({n}, 3) or ({n}, 4), got {s:?}"
        )));
    }
    let srgb8 = kind(&a)? == "u"
        && a.getattr("dtype")?
            .getattr("itemsize")?
            .extract::<usize>()?
            == 1;
    let a = real(py, "colors", &a)?;
    let c = s[1];
    let mut rgb = Vec::with_capacity(n);
    let mut alpha = (c == 4).then(|| Vec::with_capacity(n));
    let mut bad: Option<String> = None;
    for_each_row(&a, c, |i, r| {
        let conv = |v: f64| {
            if srgb8 {
                gtubes_math::srgb::srgb8_to_linear(v as u8)
            } else {
                v as f32
            }
        };
        let px = [conv(r[0]), conv(r[1]), conv(r[2])];
        if bad.is_none() && px.iter().any(|v| !(0.0..=1.0).contains(v)) {
            bad = Some(format!("point {i}: colour {px:?} is outside [0, 1]"));
        }
        rgb.push(px);
        if let Some(al) = &mut alpha {
            al.push(if srgb8 {
                r[3] as f32 / 255.0
            } else {
                r[3] as f32
            });
        }
    })?;
    if let Some(m) = bad {
        return Err(error::value(format!("colors: {m}")));
    }
    Ok((rgb, alpha))
}

/// Named attributes: per point when they have N rows, per line when they have one row per line.
fn attributes<'py>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    n: usize,
    lines: usize,
) -> PyResult<Vec<Attribute>> {
    let mut out = Vec::new();
    for (k, v) in d.iter() {
        let name: String = k.extract()?;
        let what = format!("attributes[{name:?}]");
        if name.is_empty() {
            return Err(error::value("attributes: an attribute name is empty"));
        }
        let a = real(py, &what, &v)?;
        let s = shape(&a)?;
        let (rows, comps, a) = match s.as_slice() {
            [r] => (*r, 1, a.call_method1("reshape", (*r, 1))?),
            [r, c] if *c >= 1 => (*r, *c, a),
            _ => {
                return Err(error::value(format!(
                    "{what}: expected shape (N,) or (N, k), got {s:?}"
                )))
            }
        };
        let per = if rows == n {
            Per::Point
        } else if rows == lines {
            Per::Line
        } else {
            return Err(error::value(format!(
                "{what}: {rows} rows, but there are {n} points and {lines} lines"
            )));
        };
        let mut values = Vec::with_capacity(rows * comps);
        for_each_row(&a, comps, |_, r| values.extend(r.iter().map(|&v| v as f32)))?;
        out.push(Attribute {
            name,
            per,
            components: comps,
            values,
        });
    }
    Ok(out)
}

/// The radius of streamlines without radii: the readers' default (a tenth of the median step).
fn default_radius(points: &mut [Sphere], parent: &[i64]) {
    let mut steps: Vec<f32> = parent
        .iter()
        .enumerate()
        .filter(|(_, &p)| p >= 0)
        .map(|(i, &p)| (points[i].center - points[p as usize].center).length())
        .filter(|s| *s > 0.0)
        .collect();
    let r = if steps.is_empty() {
        1.0
    } else {
        let m = steps.len() / 2;
        let (_, med, _) = steps.select_nth_unstable_by(m, f32::total_cmp);
        0.1 * *med
    };
    points.iter_mut().for_each(|p| p.radius = r);
}

#[allow(clippy::too_many_arguments)]
fn build<'py>(
    py: Python<'py>,
    mut points: Vec<Sphere>,
    parent: &[i64],
    radius_is_default: bool,
    colors_: Option<&Bound<'py, PyAny>>,
    attributes_: Option<&Bound<'py, PyDict>>,
    opacity: Option<&Bound<'py, PyAny>>,
    types: Option<&Bound<'py, PyAny>>,
) -> PyResult<Tubes> {
    let n = points.len();
    if radius_is_default {
        default_radius(&mut points, parent);
    }
    let mut set = TubeSet::new(points, parent).map_err(error::tubes)?;
    let mut per_point_opacity: Option<Vec<f32>> = None;
    let mut data_opacity = None;
    if let Some(c) = colors_.filter(|c| !c.is_none()) {
        let (rgb, alpha) = colors(py, c, n)?;
        set.set_colors(rgb).map_err(error::tubes)?;
        per_point_opacity = alpha;
    }
    if let Some(o) = opacity.filter(|o| !o.is_none()) {
        let a = asarray(py, o)?;
        if shape(&a)?.is_empty() {
            let v: f64 = a.call_method0("item")?.extract()?;
            if !(0.0..=1.0).contains(&v) {
                return Err(error::value(format!("opacity {v} is outside [0, 1]")));
            }
            data_opacity = Some(v as f32);
        } else {
            let v = vector(py, "opacity", &a)?;
            if v.len() != n {
                return Err(error::value(format!(
                    "opacity: {} values for {n} points",
                    v.len()
                )));
            }
            per_point_opacity = Some(match per_point_opacity {
                Some(al) => al.iter().zip(&v).map(|(a, b)| a * b).collect(),
                None => v,
            });
        }
    }
    if let Some(o) = per_point_opacity {
        set.set_opacity(o).map_err(error::tubes)?;
    }
    let mut loaded = Loaded::from_tubes(set);
    loaded.radius_is_default = radius_is_default;
    if let Some(d) = attributes_ {
        loaded.attributes = attributes(py, d, n, loaded.lines.len())?;
    }
    if let Some(t) = types.filter(|t| !t.is_none()) {
        let a = self::parents(py, t, n)
            .map_err(|e| error::value(e.to_string().replace("parents", "types")))?;
        let a = a.as_slice().map_err(|e| error::value(e.to_string()))?;
        loaded.point_type = a
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                i32::try_from(v)
                    .map_err(|_| error::value(format!("types: point {i}: {v} is not an SWC type")))
            })
            .collect::<PyResult<_>>()?;
    }
    Ok(Tubes {
        loaded: Arc::new(loaded),
        style: StyleOverrides::default(),
        opacity: data_opacity,
        source: Source::Arrays,
    })
}

fn xyz(p: &Sphere) -> [f32; 3] {
    p.center.to_array()
}

#[pymethods]
impl Tubes {
    #[new]
    #[pyo3(signature = (points, radii, parents, *, colors=None, attributes=None, opacity=None, types=None))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        radii: &Bound<'py, PyAny>,
        parents: &Bound<'py, PyAny>,
        colors: Option<&Bound<'py, PyAny>>,
        attributes: Option<&Bound<'py, PyDict>>,
        opacity: Option<&Bound<'py, PyAny>>,
        types: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Tubes> {
        if radii.is_none() {
            return Err(error::value(
                "radii: give a radius per point or one for all",
            ));
        }
        let (pts, _) = spheres(py, points, Some(radii))?;
        let parent = self::parents(py, parents, pts.len())?;
        let parent = parent.as_slice().map_err(|e| error::value(e.to_string()))?;
        build(py, pts, parent, false, colors, attributes, opacity, types)
    }

    /// Lines from flat points and offsets, as nibabel's ``ArraySequence`` and TRX store them.
    ///
    /// ``offsets``: the index of each line's first point (N entries), or with the end as
    /// well (N+1 entries, the last equal to the number of points). Non-decreasing, from 0.
    /// ``radius``: a scalar, an (N,) array, or None for the readers' default (a tenth of the
    /// median step, as for .trk/.tck files). No Python loop: parents are made in Rust.
    #[staticmethod]
    #[pyo3(signature = (points, offsets, radius=None, *, colors=None, attributes=None, opacity=None))]
    fn from_lines<'py>(
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        offsets: &Bound<'py, PyAny>,
        radius: Option<&Bound<'py, PyAny>>,
        colors: Option<&Bound<'py, PyAny>>,
        attributes: Option<&Bound<'py, PyDict>>,
        opacity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Tubes> {
        let (pts, default) = spheres(py, points, radius)?;
        let n = pts.len();
        let off = self::parents(py, offsets, {
            let s = shape(&asarray(py, offsets)?)?;
            s.first().copied().unwrap_or(0)
        })
        .map_err(|e| error::value(e.to_string().replace("parents", "offsets")))?;
        let off = off.as_slice().map_err(|e| error::value(e.to_string()))?;
        let mut starts: &[i64] = off;
        if let Some(&last) = starts.last() {
            if last == n as i64 && starts.len() >= 2 || (n == 0 && last == 0) {
                starts = &starts[..starts.len() - 1];
            }
        }
        if let Some(&first) = starts.first() {
            if first != 0 {
                return Err(error::value(format!(
                    "offsets: the first line must start at point 0, not {first}"
                )));
            }
        } else if n > 0 {
            return Err(error::value(format!("offsets: none given for {n} points")));
        }
        for (k, w) in starts.windows(2).enumerate() {
            if w[1] < w[0] {
                return Err(error::value(format!(
                    "offsets: line {} starts at point {} before line {k} (at {})",
                    k + 1,
                    w[1],
                    w[0]
                )));
            }
        }
        if let Some((k, &s)) = starts
            .iter()
            .enumerate()
            .find(|(_, &s)| s < 0 || s as usize >= n)
        {
            return Err(error::value(format!(
                "offsets: line {k} starts at point {s}, outside the {n} points"
            )));
        }
        let mut parent: Vec<i64> = (0..n as i64).map(|i| i - 1).collect();
        for &s in starts {
            parent[s as usize] = -1;
        }
        build(py, pts, &parent, default, colors, attributes, opacity, None)
    }

    fn __len__(&self) -> usize {
        self.loaded.tubes.len()
    }

    fn __repr__(&self) -> String {
        let s = self.loaded.tubes.stats();
        format!(
            "gtubes.Tubes({} points, {} links, {} lines, from {})",
            s.points,
            s.links,
            s.roots,
            self.label()
        )
    }

    /// (N, 3) float32 centres (a copy).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let n = self.loaded.tubes.len();
        let v: Vec<f32> = self.loaded.tubes.points().iter().flat_map(xyz).collect();
        let a = numpy::ndarray::Array2::from_shape_vec((n, 3), v)
            .map_err(|e| error::value(e.to_string()))?;
        Ok(numpy::IntoPyArray::into_pyarray(a, py))
    }

    /// (N,) float32 radii (a copy).
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let v: Vec<f32> = self
            .loaded
            .tubes
            .points()
            .iter()
            .map(|p| p.radius)
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// (N,) int64 predecessors, -1 for roots (a copy).
    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let v: Vec<i64> = self
            .loaded
            .tubes
            .parent()
            .iter()
            .map(|&p| {
                if p == gtubes_tubes::NO_PARENT {
                    -1
                } else {
                    p as i64
                }
            })
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// Number of links (points with a predecessor).
    #[getter]
    fn n_links(&self) -> usize {
        self.loaded.tubes.stats().links
    }

    /// Number of lines or trees (roots).
    #[getter]
    fn n_lines(&self) -> usize {
        self.loaded.lines.len()
    }

    /// ((xmin, ymin, zmin), (xmax, ymax, zmax)) of the spheres, radii included; None if empty.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        let b = gtubes_mesh::tube_bounds(&self.loaded.tubes);
        if b.is_empty() {
            return Ok(None);
        }
        Some(PyTuple::new(py, [b.min.to_array(), b.max.to_array()])).transpose()
    }

    /// Names of the attributes (per point or per line).
    #[getter]
    fn attribute_names(&self) -> Vec<String> {
        self.loaded
            .attributes
            .iter()
            .map(|a| a.name.clone())
            .collect()
    }

    /// The SWC type of each point (int32), or None when the data has none.
    #[getter]
    fn swc_types<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<i32>>> {
        (!self.loaded.point_type.is_empty())
            .then(|| PyArray1::from_vec(py, self.loaded.point_type.clone()))
    }
}

/// Loads a data file (.swc, .trk, .tck, .trx, .vtk, .tubes, .gtubes, ...) with the CLI's
/// readers, or a scene file (.toml). ``**options`` are style keywords (``radius=``,
/// ``color_by=``, ...) kept as the defaults of every ``Scene`` built from it.
#[pyfunction]
#[pyo3(signature = (path, **options))]
pub fn load(
    py: Python<'_>,
    path: std::path::PathBuf,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Tubes> {
    let o = options::parse(options, Accept::Style)?;
    let input = path.to_string_lossy().into_owned();
    let (loaded, source) = if gtubes_request::is_scene(&input) {
        let req = Request::from_scene_file(&path).map_err(error::request)?;
        let tubes = py
            .detach(|| req.load(&Quiet))
            .map_err(error::request)?
            .tubes;
        (
            Loaded::from_tubes(tubes),
            Source::SceneFile(input, Box::new(req)),
        )
    } else {
        let l = py
            .detach(|| gtubes_request::load_raw(&input, &Quiet))
            .map_err(error::request)?;
        for w in &l.warnings {
            crate::scene::warn(py, w)?;
        }
        (l, Source::File(input))
    };
    Ok(Tubes {
        loaded: Arc::new(loaded),
        style: o.style,
        opacity: o.data_opacity,
        source,
    })
}
