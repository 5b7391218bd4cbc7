"""A first look, notebook style: a real neuron and a real tractogram, rendered from Python.

    python python/examples/neuron_and_tractogram.py [OUTPUT_DIR]

Writes neuron.png and tractogram.png (in a notebook, the last expression of a cell, e.g.
``img``, shows itself: ``Image._repr_png_``). Data: the repository's test copies (see
tests/data/LICENSES.md).
"""

import sys
from pathlib import Path

import numpy as np

import gtubes

ROOT = Path(__file__).resolve().parents[2]
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(".")
out.mkdir(parents=True, exist_ok=True)

# %% A neuron (SWC): coloured by SWC type, seen from the side, with shadows and occlusion.
neuron = gtubes.load(ROOT / "tests/data/swc/morphio_nrn_ordering.swc")
print(neuron)
scene = gtubes.Scene(neuron, color_by="type")
cam = gtubes.Camera.fit(scene, view=(0, 0, 1), size=(640, 480))
img = scene.render(cam, size=(640, 480), renderer="scivis", spp=8)
(out / "neuron.png").write_bytes(img._repr_png_())
print("neuron:", scene.info()["links"], "links,", f"{np.isfinite(scene.depth(cam, (640, 480))).mean():.0%} of pixels covered")

# %% A tractogram (TrackVis .trk): coloured by direction (|dx|, |dy|, |dz| as RGB, the
# tractography convention), from the left (sagittal, RAS+), thin tubes.
tracts = gtubes.load(ROOT / "tests/data/trk/dipy_minimal_bundles_sub_1_AF_L.trk")
print(tracts)
scene = gtubes.Scene(tracts, color_by="direction", radius=0.4)
cam = gtubes.Camera.fit(scene, view="sagittal", size=(640, 480))
img = scene.render(cam, size=(640, 480), renderer="scivis", spp=8, background=(1, 1, 1))
(out / "tractogram.png").write_bytes(img._repr_png_())
print("tractogram:", tracts.n_lines, "streamlines")

# %% The same tractogram through nibabel, if it is installed (numpy in: no file written).
try:
    import nibabel as nib
except ImportError:
    nib = None
if nib is not None:
    f = nib.streamlines.load(str(ROOT / "tests/data/trk/dipy_minimal_bundles_sub_1_AF_L.trk"))
    t = gtubes.from_streamlines(f.streamlines, radius=0.4)
    same = gtubes.Scene(t, color_by="direction").depth(cam, (160, 120))
    print("via nibabel:", t.n_lines, "streamlines,", int(np.isfinite(same).sum()), "pixels hit at 160x120")
