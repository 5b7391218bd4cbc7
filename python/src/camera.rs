//! `gtubes.Camera`: a pinhole pose in the CLI's convention (`--camera-pos`, `--camera-target`,
//! `--camera-up`, `--fovy`), and the presets of `gtubes_request::CameraRequest` (the tight
//! `far` fit, `peers`, `near`, named RAS+ views, orbit and elevation). The image size is given
//! when rendering; only the `far` fit depends on the aspect ratio, so `Camera.fit` takes the
//! size it fits for.

use gtubes_math::Aabb;
use gtubes_request::{CameraPreset, CameraRequest};
use pyo3::prelude::*;

use crate::error;

/// A pinhole camera: eye ``pos`` looking at ``target`` with ``up`` and a vertical field of view
/// ``fovy`` in degrees, as ``--camera-pos/--camera-target/--camera-up/--fovy`` of the CLI.
/// Image rows go from the top (numpy order).
#[pyclass(frozen, module = "gtubes._gtubes")]
#[derive(Clone)]
pub struct Camera {
    /// Eye.
    #[pyo3(get)]
    pub pos: (f64, f64, f64),
    /// Point looked at (the orbit centre).
    #[pyo3(get)]
    pub target: (f64, f64, f64),
    /// Up vector as given.
    #[pyo3(get)]
    pub up: (f64, f64, f64),
    /// Vertical field of view in degrees.
    #[pyo3(get)]
    pub fovy: f64,
}

fn arr(v: (f64, f64, f64)) -> [f64; 3] {
    [v.0, v.1, v.2]
}

fn tup(v: [f64; 3]) -> (f64, f64, f64) {
    (v[0], v[1], v[2])
}

/// A size `(W, H)`, checked as `--size`.
pub fn size(s: (u32, u32)) -> PyResult<(u32, u32)> {
    gtubes_request::value::parse_size(&format!("{}x{}", s.0, s.1))
        .map_err(|m| error::value(format!("size={m}")))
}

impl Camera {
    /// The renderer's camera for an image of `w` × `h` pixels.
    pub fn at(&self, (w, h): (u32, u32)) -> PyResult<gtubes_render::Camera> {
        let (w, h) = size((w, h))?;
        gtubes_render::Camera::look_at(
            arr(self.pos),
            arr(self.target),
            arr(self.up),
            self.fovy,
            w,
            h,
        )
        .map_err(|e| error::value(format!("invalid camera: {e}")))
    }

    /// The pose `req` gives for `tubes` (the CLI's rule: bounds with radii included).
    pub fn resolve(req: &CameraRequest, tubes: &gtubes_tubes::TubeSet) -> PyResult<Camera> {
        let bounds = gtubes_mesh::tube_bounds(tubes);
        Self::resolve_in(req, tubes, bounds)
    }

    fn resolve_in(
        req: &CameraRequest,
        tubes: &gtubes_tubes::TubeSet,
        bounds: Aabb,
    ) -> PyResult<Camera> {
        Self::resolve_with(req, tubes, bounds, &[])
    }

    /// As the CLI: fitted to the tubes' `bounds` and `extra` outline points (the context's:
    /// meshes, the volume's box or its slices' pieces).
    pub fn resolve_with(
        req: &CameraRequest,
        tubes: &gtubes_tubes::TubeSet,
        bounds: Aabb,
        extra: &[([f64; 3], f64)],
    ) -> PyResult<Camera> {
        let p = req
            .pose_with(tubes, bounds, extra)
            .map_err(error::request)?;
        let cam = Camera {
            pos: tup(p.eye),
            target: tup(p.target),
            up: tup(p.up),
            fovy: req.fovy,
        };
        cam.at(req.size)?;
        Ok(cam)
    }
}

/// The tube set of a `Tubes` or a `Scene` (the scene's is styled: radii as rendered).
fn tubes_of(obj: &Bound<'_, PyAny>) -> PyResult<std::sync::Arc<gtubes_tubes::TubeSet>> {
    if let Ok(s) = obj.cast::<crate::scene::Scene>() {
        return Ok(s.get().tubes.clone());
    }
    if let Ok(t) = obj.cast::<crate::tubes::Tubes>() {
        return Ok(std::sync::Arc::new(t.get().loaded.tubes.clone()));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(
        "expected a gtubes.Tubes or a gtubes.Scene",
    ))
}

#[pymethods]
impl Camera {
    #[new]
    #[pyo3(signature = (pos, target, up=(0.0, 1.0, 0.0), fovy=40.0))]
    fn new(
        pos: (f64, f64, f64),
        target: (f64, f64, f64),
        up: (f64, f64, f64),
        fovy: f64,
    ) -> PyResult<Camera> {
        let c = Camera {
            pos,
            target,
            up,
            fovy,
        };
        c.at((1, 1))?;
        Ok(c)
    }

    /// Fitted to ``tubes`` (a ``Tubes`` or a ``Scene``; a scene's styled radii count) for an
    /// image of ``size``, as the CLI does without ``--camera-pos``.
    ///
    /// ``view``: direction from the data towards the eye, a vector or a named RAS+ view
    /// (``"axial"``, ``"sagittal"``, ``"coronal"``, ``"left"``, ...: ``--view``).
    /// ``preset``: ``"far"`` (the tight fit, default), ``"peers"`` (the bounding sphere fills
    /// the height) or ``"near"``. ``orbit``/``elevation``: degrees about the up axis / towards it.
    #[staticmethod]
    #[pyo3(signature = (tubes, view=None, *, size=(1024, 768), preset="far", up=None, fovy=40.0, orbit=0.0, elevation=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn fit(
        tubes: &Bound<'_, PyAny>,
        view: Option<&Bound<'_, PyAny>>,
        size: (u32, u32),
        preset: &str,
        up: Option<(f64, f64, f64)>,
        fovy: f64,
        orbit: f64,
        elevation: f64,
    ) -> PyResult<Camera> {
        let set = tubes_of(tubes)?;
        let mut req = CameraRequest {
            size: self::size(size)?,
            up: up.map(arr),
            fovy,
            preset: match preset.to_ascii_lowercase().as_str() {
                "far" => CameraPreset::Far,
                "peers" => CameraPreset::Peers,
                "near" => CameraPreset::Near,
                _ => {
                    return Err(error::value(format!(
                        "preset: `{preset}` is not one of far, peers, near"
                    )))
                }
            },
            orbit,
            elevation,
            ..CameraRequest::default()
        };
        if let Some(v) = view.filter(|v| !v.is_none()) {
            let text = match v.extract::<String>() {
                Ok(s) => s,
                Err(_) => {
                    let d: (f64, f64, f64) = v.extract()?;
                    format!("{},{},{}", d.0, d.1, d.2)
                }
            };
            let d = gtubes_request::value::parse_view(&text)
                .map_err(|m| error::value(format!("view={m}")))?;
            req.set_view(d);
        }
        Camera::resolve(&req, &set)
    }

    /// ``fit(tubes, preset="far", ...)``: the data fills the frame with a 5% margin.
    #[staticmethod]
    #[pyo3(signature = (tubes, view=None, *, size=(1024, 768), up=None, fovy=40.0))]
    fn far(
        tubes: &Bound<'_, PyAny>,
        view: Option<&Bound<'_, PyAny>>,
        size: (u32, u32),
        up: Option<(f64, f64, f64)>,
        fovy: f64,
    ) -> PyResult<Camera> {
        Camera::fit(tubes, view, size, "far", up, fovy, 0.0, 0.0)
    }

    /// ``fit(tubes, preset="near", ...)``: the centroid of the points from close by.
    #[staticmethod]
    #[pyo3(signature = (tubes, view=None, *, size=(1024, 768), up=None, fovy=40.0))]
    fn near(
        tubes: &Bound<'_, PyAny>,
        view: Option<&Bound<'_, PyAny>>,
        size: (u32, u32),
        up: Option<(f64, f64, f64)>,
        fovy: f64,
    ) -> PyResult<Camera> {
        Camera::fit(tubes, view, size, "near", up, fovy, 0.0, 0.0)
    }

    /// This camera turned ``degrees`` about the up axis through the target, then raised by
    /// ``elevation`` degrees (``--orbit``/``--elevation``).
    #[pyo3(signature = (degrees, elevation=0.0))]
    fn orbit(&self, degrees: f64, elevation: f64) -> PyResult<Camera> {
        let req = CameraRequest {
            size: (1, 1),
            pos: Some(arr(self.pos)),
            target: Some(arr(self.target)),
            up: Some(arr(self.up)),
            fovy: self.fovy,
            orbit: degrees,
            elevation,
            ..CameraRequest::default()
        };
        Camera::resolve_in(&req, &gtubes_tubes::TubeSet::default(), Aabb::EMPTY)
    }

    /// The camera as CLI options (``--camera-pos X,Y,Z --camera-target ... --fovy F``).
    fn to_args(&self) -> String {
        let f = |v: (f64, f64, f64)| format!("{:?},{:?},{:?}", v.0, v.1, v.2);
        format!(
            "--camera-pos {} --camera-target {} --camera-up {} --fovy {:?}",
            f(self.pos),
            f(self.target),
            f(self.up),
            self.fovy
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "gtubes.Camera(pos={:?}, target={:?}, up={:?}, fovy={:?})",
            self.pos, self.target, self.up, self.fovy
        )
    }

    fn __eq__(&self, other: &Camera) -> bool {
        (self.pos, self.target, self.up, self.fovy)
            == (other.pos, other.target, other.up, other.fovy)
    }
}
