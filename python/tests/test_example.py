"""The notebook-style example runs and renders both images."""

import subprocess
import sys
from pathlib import Path

import numpy as np

import gtubes

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "neuron_and_tractogram.py"


def png_size(data: bytes):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_example_renders_a_neuron_and_a_tractogram(tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLE), str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "neuron:" in r.stdout and "tractogram:" in r.stdout
    for name in ("neuron.png", "tractogram.png"):
        data = (tmp_path / name).read_bytes()
        assert png_size(data) == (640, 480)
        assert len(data) > 20_000, f"{name} looks empty ({len(data)} bytes)"


def test_direction_colours_follow_the_streamlines(data):
    # Coloured by direction, a bundle running mostly along one axis is dominated by that
    # channel: check it against the mean absolute step of its own points.
    t = gtubes.load(data / "trk" / "dipy_minimal_bundles_sub_1_AF_L.trk")
    scene = gtubes.Scene(t, color_by="direction", radius=0.4)
    cam = gtubes.Camera.fit(scene, view="sagittal", size=(160, 120))
    alb = scene.albedo(cam, (160, 120))
    hit = np.isfinite(scene.depth(cam, (160, 120)))
    steps = np.abs(np.diff(t.points, axis=0))[t.parents[1:] >= 0]
    dominant = int(np.argmax(steps.mean(axis=0)))
    assert int(np.argmax(alb[hit].mean(axis=0))) == dominant
