"""Type stubs of the extension module ``gtubes._gtubes`` (written in Rust with PyO3)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Vec3 = Tuple[float, float, float]
Size = Tuple[int, int]
ArrayLike = npt.ArrayLike

class Tubes:
    """Validated control points: spheres, each with a predecessor (-1 starts a line or tree).

    ``points`` (N, 3) float32/float64; ``radii`` (N,) or a scalar; ``parents`` (N,) integers
    (a float array is refused); ``colors`` (N, 3|4) linear floats or uint8 sRGB (a 4th
    column is opacity); ``attributes`` ``{name: (N,) | (N, k) | (lines,)}``; ``opacity`` a
    scalar or (N,); ``types`` (N,) SWC types. Errors raise ``ValueError`` naming the point.
    """

    def __init__(
        self,
        points: ArrayLike,
        radii: Union[float, ArrayLike],
        parents: ArrayLike,
        *,
        colors: Optional[ArrayLike] = None,
        attributes: Optional[Mapping[str, ArrayLike]] = None,
        opacity: Union[None, float, ArrayLike] = None,
        types: Optional[ArrayLike] = None,
    ) -> None: ...
    @staticmethod
    def from_lines(
        points: ArrayLike,
        offsets: ArrayLike,
        radius: Union[None, float, ArrayLike] = None,
        *,
        colors: Optional[ArrayLike] = None,
        attributes: Optional[Mapping[str, ArrayLike]] = None,
        opacity: Union[None, float, ArrayLike] = None,
    ) -> "Tubes":
        """Lines from flat points and the index of each line's first point (N or N+1 entries,
        as nibabel and TRX store them); ``radius=None``: the readers' default."""
    def __len__(self) -> int: ...
    @property
    def points(self) -> npt.NDArray[np.float32]:
        """(N, 3) float32 centres (a copy)."""
    @property
    def radii(self) -> npt.NDArray[np.float32]:
        """(N,) float32 radii (a copy)."""
    @property
    def parents(self) -> npt.NDArray[np.int64]:
        """(N,) int64 predecessors, -1 for roots (a copy)."""
    @property
    def n_links(self) -> int:
        """Number of links."""
    @property
    def n_lines(self) -> int:
        """Number of lines or trees."""
    @property
    def bounds(self) -> Optional[Tuple[Vec3, Vec3]]:
        """(min, max) corners, radii included; None when empty."""
    @property
    def attribute_names(self) -> List[str]:
        """Names of the attributes."""
    @property
    def swc_types(self) -> Optional[npt.NDArray[np.int32]]:
        """SWC type per point, or None."""

class Camera:
    """A pinhole camera in the CLI's convention (``--camera-pos/-target/-up/--fovy``)."""

    pos: Vec3
    target: Vec3
    up: Vec3
    fovy: float
    def __init__(self, pos: Vec3, target: Vec3, up: Vec3 = (0.0, 1.0, 0.0), fovy: float = 40.0) -> None: ...
    @staticmethod
    def fit(
        tubes: Union[Tubes, "Scene"],
        view: Union[None, str, Vec3] = None,
        *,
        size: Size = (1024, 768),
        preset: str = "far",
        up: Optional[Vec3] = None,
        fovy: float = 40.0,
        orbit: float = 0.0,
        elevation: float = 0.0,
    ) -> "Camera":
        """Fitted as the CLI does without ``--camera-pos`` (``preset`` far|peers|near,
        ``view`` a vector or a named RAS+ view)."""
    @staticmethod
    def far(tubes: Union[Tubes, "Scene"], view: Union[None, str, Vec3] = None, *, size: Size = (1024, 768), up: Optional[Vec3] = None, fovy: float = 40.0) -> "Camera":
        """``fit(preset="far")``."""
    @staticmethod
    def near(tubes: Union[Tubes, "Scene"], view: Union[None, str, Vec3] = None, *, size: Size = (1024, 768), up: Optional[Vec3] = None, fovy: float = 40.0) -> "Camera":
        """``fit(preset="near")``."""
    def orbit(self, degrees: float, elevation: float = 0.0) -> "Camera":
        """Turned about the up axis through the target, then raised (``--orbit``/``--elevation``)."""
    def to_args(self) -> str:
        """The CLI options of this camera."""

class Scene:
    """Tubes styled (the CLI's style flags as keywords), merged and built once."""

    def __init__(self, tubes: Union[Tubes, Sequence[Tubes]], **style: Any) -> None: ...
    def render(self, camera: Camera, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]:
        """(H, W, 4) float32: linear RGB over the background, alpha = centre-ray coverage."""
    def depth(self, camera: Camera, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]:
        """(H, W) float32 centre-ray depth, inf on a miss (``--depth``)."""
    def normal(self, camera: Camera, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]:
        """(H, W, 3) float32 normals (``--normal``)."""
    def albedo(self, camera: Camera, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]:
        """(H, W, 3) float32 albedo (``--albedo``)."""
    def surface_count(self, camera: Camera, size: Size = (1024, 768), transparency: Optional[str] = None) -> npt.NDArray[np.float32]:
        """(H, W) float32 surfaces crossed (``--surface-count``)."""
    def camera(self, size: Size = (1024, 768)) -> Camera:
        """The CLI's default camera for this scene."""
    def info(self) -> Dict[str, Any]:
        """``gtubes info --json`` as a dict."""
    @property
    def n_links(self) -> int: ...
    @property
    def bounds(self) -> Optional[Tuple[Vec3, Vec3]]: ...
    def __len__(self) -> int: ...
    def show(self, size: Size = (1024, 768), camera: Optional[Camera] = None) -> None:
        """Opens the interactive viewer window (needs a display)."""

def load(path: Union[str, "PathLike[str]"], **options: Any) -> Tubes:
    """Loads a data file or a scene file with the CLI's readers."""

def to_srgb8(image: npt.NDArray[np.float32]) -> npt.NDArray[np.uint8]:
    """(H, W, 3|4) linear float → uint8 sRGB (alpha scaled)."""

def encode_png(image: npt.NDArray[np.uint8]) -> bytes:
    """(H, W, 3|4) uint8 → PNG bytes."""

def option_names() -> Dict[str, List[str]]:
    """The style and render keyword names."""
