"""Benchmarks of the Python binding (never a test): numbers for the issue's targets.

    python python/bench/bench.py [SCENE.tubes] [--cli PATH] [--frames N]

1. ``Tubes`` from 1M-point numpy arrays (float32 and float64): seconds, and the bytes the
   arrays hold vs the bytes the tube set keeps (one copy), vs the ``Scene`` build.
2. ``scene.render`` at 1024x1024, one sample per pixel, of SCENE (default: the peers'
   1M-link neuron, ``python3 shared/peers/gen.py neuron --links 1000000 -o ...``) against
   ``gtubes bench`` for the same camera: median CPU seconds (getrusage, all threads) and wall
   seconds per frame, the programs alternated.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import gtubes


def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timed(f):
    c0, t0 = cpu(), time.perf_counter()
    out = f()
    return out, time.perf_counter() - t0, cpu() - c0


def rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def arrays_bench(n=1_000_000):
    rng = np.random.default_rng(0)
    steps = rng.normal(size=(n, 3))
    pts64 = steps.cumsum(axis=0)
    radii = np.full(n, 0.3)
    parents = np.arange(n, dtype=np.int64) - 1
    parents[::1000] = -1
    rows = []
    for name, pts, r in [("float64", pts64, radii), ("float32", pts64.astype(np.float32), radii.astype(np.float32))]:
        times = []
        for _ in range(5):
            before = rss_mb()
            t, wall, c = timed(lambda: gtubes.Tubes(pts, r, parents))
            grew = rss_mb() - before
            times.append((wall, c, grew))
            del t
        wall = statistics.median(x[0] for x in times)
        grew = statistics.median(x[2] for x in times)
        t = gtubes.Tubes(pts, r, parents)
        _, swall, scpu = timed(lambda: gtubes.Scene(t))
        rows.append({
            "dtype": name, "points": n, "tubes_s": round(wall, 4), "scene_build_s": round(swall, 3),
            "tubes_share_of_build": round(wall / swall, 4),
            "input_mb": round((pts.nbytes + r.nbytes + parents.nbytes) / 2**20, 1),
            "tube_set_mb": round(n * (16 + 4) / 2**20, 1),
            "rss_growth_mb": round(grew, 1),
        })
    return rows


def cli_camera(cli, scene_file, size):
    r = subprocess.run([cli, "bench", scene_file, "--size", size, "--frames", "1", "--print-camera"], capture_output=True, text=True, check=True)
    line = [l for l in r.stderr.splitlines() if l.startswith("--camera-pos")][0].split()
    vec = lambda s: tuple(float(v) for v in s.split(","))
    opts = dict(zip(line[::2], line[1::2]))
    return gtubes.Camera(vec(opts["--camera-pos"]), vec(opts["--camera-target"]), vec(opts["--camera-up"]), float(opts["--fovy"])), line


def render_bench(cli, scene_file, frames, rounds):
    size = (1024, 1024)
    cam, args = cli_camera(cli, scene_file, "1024x1024")
    (scene, build_s, _) = timed(lambda: gtubes.Scene(gtubes.load(scene_file)))
    py_cpu, py_wall, cli_cpu, cli_wall = [], [], [], []
    for _ in range(rounds):
        for _ in range(frames):
            _, w, c = timed(lambda: scene.render(cam, size, spp=1))
            py_wall.append(w)
            py_cpu.append(c)
        r = subprocess.run([cli, "bench", scene_file, "--size", "1024x1024", "--frames", str(frames), "--json", *args], capture_output=True, text=True, check=True)
        j = json.loads(r.stdout)
        cli_cpu.append(j.get("cpu_s", j.get("frame_cpu_s")))
        cli_wall.append(j.get("frame_s"))
    return {
        "scene": scene_file, "links": scene.n_links, "build_s": round(build_s, 2), "camera": " ".join(args),
        "python_cpu_s_per_frame": round(statistics.median(py_cpu), 4),
        "python_wall_s_per_frame": round(statistics.median(py_wall), 4),
        "cli_cpu_s_per_frame": cli_cpu, "cli_wall_s_per_frame": cli_wall,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene", nargs="?", default="/tmp/scenes/neuron_1m.tubes")
    ap.add_argument("--cli", default=str(Path(__file__).resolve().parents[2] / "target" / "release" / "gtubes"))
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    print(json.dumps({"arrays": arrays_bench()}, indent=1))
    if os.path.exists(a.scene):
        r = render_bench(a.cli, a.scene, a.frames, a.rounds)
        r["cli_cpu_median"] = statistics.median(r["cli_cpu_s_per_frame"])
        r["python_over_cli_cpu"] = round(r["python_cpu_s_per_frame"] / r["cli_cpu_median"], 3)
        print(json.dumps({"render": r}, indent=1))
    else:
        print(f"{a.scene} not found: generate it with gen.py (see the docstring)", file=sys.stderr)


if __name__ == "__main__":
    main()
