from os import PathLike
from typing import Any, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _gtubes
from ._gtubes import Camera as Camera, Tubes as Tubes, encode_png as encode_png, option_names as option_names, to_srgb8 as to_srgb8
from ._convert import (
    from_morphio as from_morphio,
    from_navis as from_navis,
    from_pyvista as from_pyvista,
    from_streamlines as from_streamlines,
    from_trx as from_trx,
)

__version__: str
Size = Tuple[int, int]

def load(path: Union[str, "PathLike[str]"], **options: Any) -> Tubes: ...

class Image(np.ndarray):
    def _repr_png_(self) -> bytes: ...
    def to_srgb8(self) -> npt.NDArray[np.uint8]: ...

class Scene(_gtubes.Scene):
    def render(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> Image: ...  # type: ignore[override]
    def depth(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]: ...  # type: ignore[override]
    def normal(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]: ...  # type: ignore[override]
    def albedo(self, camera: Optional[Camera] = None, size: Size = (1024, 768), **settings: Any) -> npt.NDArray[np.float32]: ...  # type: ignore[override]
    def surface_count(self, camera: Optional[Camera] = None, size: Size = (1024, 768), transparency: Optional[str] = None) -> npt.NDArray[np.float32]: ...  # type: ignore[override]
    def show(self, size: Size = (1024, 768), camera: Optional[Camera] = None) -> None: ...
    def _repr_png_(self) -> bytes: ...
