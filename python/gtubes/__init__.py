"""gtubes: a fast, exact CPU ray tracer for generalized tubes (neurons, tractograms, flow lines).

numpy arrays in, numpy images out::

    import gtubes, numpy as np
    t = gtubes.load("neuron.swc")                 # or gtubes.Tubes(points, radii, parents)
    scene = gtubes.Scene(t, color_by="type")      # style keywords = the CLI's flags
    cam = gtubes.Camera.fit(scene, view="sagittal", size=(800, 600))
    img = scene.render(cam, size=(800, 600), renderer="scivis")   # (600, 800, 4) float32
    gtubes.to_srgb8(img)                          # (600, 800, 4) uint8 for display

The package calls the same library path as the ``gtubes`` command line (``gtubes-request``:
load, style, camera, settings) and the same renderers, so an image, a depth map or an
``info()`` here equals the CLI's for the same input and options.

Converters import their library only when called: :func:`from_navis`, :func:`from_morphio`,
:func:`from_streamlines` (nibabel / DIPY), :func:`from_trx`, :func:`from_pyvista`.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from . import _gtubes
from ._gtubes import Camera, Tubes, encode_png, option_names, to_srgb8
from ._gtubes import load as _load
from ._convert import from_morphio, from_navis, from_pyvista, from_streamlines, from_trx

__version__: str = _gtubes.__version__

__all__ = [
    "Tubes",
    "Camera",
    "Scene",
    "Image",
    "load",
    "to_srgb8",
    "encode_png",
    "option_names",
    "from_navis",
    "from_morphio",
    "from_streamlines",
    "from_trx",
    "from_pyvista",
]

Size = Tuple[int, int]


def load(path: Union[str, "os.PathLike[str]"], **options: Any) -> Tubes:
    """Loads a data file (.swc, .trk, .tck, .trx, .vtk, .tubes, .gtubes, ...) with the CLI's
    readers, or a scene file (.toml).

    ``**options`` are style keywords (``radius=``, ``color_by=``, ``types=``, ...: the CLI's
    style flags) kept as the defaults of every :class:`Scene` built from the result. The
    readers' warnings become Python warnings; a bad file raises ``ValueError`` naming the file
    and the line or byte offset.
    """
    return _load(os.fspath(path), **options)


class Image(np.ndarray):
    """A rendered image: an (H, W, 4) float32 numpy array (linear RGB, alpha = coverage of
    the centre ray) that shows itself in a notebook (``_repr_png_``, sRGB as the CLI's PNG)."""

    def _repr_png_(self) -> bytes:
        rgb = np.ascontiguousarray(np.asarray(self, dtype=np.float32)[..., :3])
        return encode_png(to_srgb8(rgb))

    def to_srgb8(self) -> np.ndarray:
        """``gtubes.to_srgb8(self)``: (H, W, 4) uint8."""
        return to_srgb8(np.asarray(self, dtype=np.float32))


def _has_display() -> bool:
    return any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


class Scene(_gtubes.Scene):
    __doc__ = _gtubes.Scene.__doc__

    def _cam(self, camera: Optional[Camera], size: Size) -> Camera:
        return self.camera(size) if camera is None else camera

    def render(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> Image:  # type: ignore[override]
        """Renders an (H, W, 4) float32 image (an :class:`Image`): linear RGB composited over
        the background, as the CLI's ``.npy`` output, and alpha = 1 where the pixel's centre
        ray hits. ``camera=None``: :meth:`camera` (the CLI's default view).

        ``**settings`` are the CLI's render flags: ``renderer="raycast"|"scivis"|"pathtracer"``,
        ``spp``, ``seed``, ``time_limit``, ``max_depth``, ``material``, ``roughness``,
        ``emission``, ``light`` (a spec or a list: ``"dir:X,Y,Z[:E]"``, ``"sky:gradient"``, ...),
        ``ao_samples``, ``ao_distance``, ``opacity``, ``transparency``, ``background``,
        ``min_pixel_width``, ``threads``. The GIL is released; Ctrl+C interrupts the render.
        """
        return super().render(self._cam(camera, size), size, **settings).view(Image)

    def depth(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> np.ndarray:  # type: ignore[override]
        """(H, W) float32 distance along each centre ray to the first hit, ``inf`` on a miss:
        the CLI's ``--depth``, bit for bit."""
        return super().depth(self._cam(camera, size), size, **settings)

    def normal(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> np.ndarray:  # type: ignore[override]
        """(H, W, 3) float32 mean unit normal of the first hit (0 on a miss): ``--normal``."""
        return super().normal(self._cam(camera, size), size, **settings)

    def albedo(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> np.ndarray:  # type: ignore[override]
        """(H, W, 3) float32 mean base colour of the first hit (0 on a miss): ``--albedo``."""
        return super().albedo(self._cam(camera, size), size, **settings)

    def surface_count(self, camera: Optional[Camera] = None, size: Size = (1024, 768), transparency: Optional[str] = None) -> np.ndarray:  # type: ignore[override]
        """(H, W) float32 exterior surfaces crossed by each centre ray: ``--surface-count``."""
        return super().surface_count(self._cam(camera, size), size, transparency)

    def show(self, size: Size = (1024, 768), camera: Optional[Camera] = None) -> None:  # type: ignore[override]
        """Opens the interactive viewer (the ``gtubes view`` window) on this scene and returns
        when it is closed. Raises ``RuntimeError`` where there is no display."""
        if not _has_display():
            raise RuntimeError("Scene.show(): no display (DISPLAY/WAYLAND_DISPLAY unset); use render() or the notebook image")
        super().show(size, camera)

    def _repr_png_(self) -> bytes:
        return self.render(size=(640, 480))._repr_png_()
