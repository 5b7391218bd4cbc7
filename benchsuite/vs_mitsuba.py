#!/usr/bin/env python3
"""gtubes' path tracer vs Mitsuba 3's `path` integrator on the same tubes, camera and light,
alternating the two programs, CPU seconds per sample beside wall time, medians of ratios, the
mean radiance of both images and a side-by-side picture.

    python3 benchsuite/vs_mitsuba.py [SCENE ...] [--size 256] [--spp 256] [--rounds 3]
                                     [--threads 2] [--eye X,Y,Z --target X,Y,Z] [--fov 40]

SCENE: a peer scene file (`.tubes`, `.swc`, `.txt`: what ../shared/peers/gen.py writes and
tubes_io reads), or `demo` (the built-in neuron, converted with `gtubes convert`). Default: demo.

The scene both programs render: every tube Lambertian with reflectance 0.5 (gtubes `--material
diffuse --color 0.5,0.5,0.5`, linear; Mitsuba `diffuse`), lit only by a uniform sky of radiance 1
(gtubes `--light sky:uniform:1`; Mitsuba `constant`), paths of unlimited depth ended by Russian
roulette (gtubes `--max-depth 1000`, never reached; Mitsuba `max_depth -1`), box-filtered pixels.
Mitsuba's shape is `linearcurve` (Embree's round linear curves: the same exact surface as
gtubes' tubes), its variant `scalar_rgb` (the LLVM variants need a newer libLLVM than this
machine's: "Cannot select fmaximum"). The camera is the peers' fitted one (camera.py: from
--view at R / sin(fovy/2)) unless --eye/--target are given.

Needs: a Python with mitsuba, numpy and pillow (`python3 -m venv /tmp/mitv &&
/tmp/mitv/bin/pip install mitsuba numpy pillow`, then run this script with that Python) and a
release build of gtubes (`cargo build --release`).

Timing: Mitsuba's is `time.process_time()` around `mi.render` (all its threads; the scene
build is not counted); gtubes' is getrusage of the child process, the whole `gtubes render`
(load, BVH build and writing the outputs included, so the ratio is conservative for gtubes).
Each round also runs gtubes once more at 1 spp (same flags), so that the render alone can be
compared too: gtubes' render-only CPU s per sample is (CPU s at SPP − CPU s at 1) / (SPP − 1),
the process's fixed costs (load, build, outputs, which the Mitsuba figure leaves out) cancelled.
The mean radiance is taken over the interior tube pixels (the centre rays of the pixel and of its
4 neighbours hit a tube in gtubes' depth AOV, so the whole pixel is tube) and over the image; gtubes renders with a different seed each round, so the spread of its
means over the rounds is the noise against which the two programs' difference is judged.
Writes benchsuite/runs/<date>-vs-mitsuba.jsonl and, per scene, /tmp/gtubes-vs-mitsuba/NAME.png
(gtubes | Mitsuba | 4 x |difference|, sRGB).
"""
import argparse
import datetime
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# ../shared/peers beside the checkout (a worktree one level deeper finds it one more up).
PEERS = next((p for p in (os.path.join(ROOT, "..", "shared", "peers"),
                          os.path.join(ROOT, "..", "..", "shared", "peers"))
              if os.path.isdir(p)), os.path.join(ROOT, "..", "shared", "peers"))
sys.path.insert(0, PEERS)
import tubes_io  # noqa: E402
from camera import Camera  # noqa: E402

OUT = "/tmp/gtubes-vs-mitsuba"


def vec(s):
    v = [float(x) for x in s.split(",")]
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"{s!r}: expected X,Y,Z")
    return np.array(v)


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def scene_file(exe, name):
    if name != "demo":
        return name
    path = os.path.join(OUT, "demo.tubes")
    if not os.path.exists(path):
        subprocess.run([exe, "convert", "demo", path], check=True, capture_output=True)
    return path


def camera(pts, a):
    lo = (pts[:, :3] - pts[:, 3:4]).min(0)
    hi = (pts[:, :3] + pts[:, 3:4]).max(0)
    cam = Camera(lo, hi, a.size, a.size, view=a.view, fov=a.fov)
    if a.eye is None:
        return cam.eye, cam.center, cam.u
    f = a.target - a.eye
    f /= np.linalg.norm(f)
    up = np.array([0.0, 1.0, 0.0]) if abs(f[1]) <= 0.999 else np.array([0.0, 0.0, 1.0])
    s = np.cross(f, up)
    u = np.cross(s / np.linalg.norm(s), f)
    return a.eye, a.target, u


def mitsuba_scene(mi, curves, eye, target, up, a):
    T = mi.ScalarTransform4f
    look = T().look_at(origin=eye.tolist(), target=target.tolist(), up=up.tolist())
    return mi.load_dict({
        "type": "scene",
        "tubes": {"type": "linearcurve", "filename": curves,
                  "bsdf": {"type": "diffuse",
                           "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}},
        "sensor": {"type": "perspective", "fov": a.fov, "fov_axis": "y", "to_world": look,
                   "near_clip": 1e-4 * float(np.linalg.norm(target - eye)),
                   "film": {"type": "hdrfilm", "width": a.size, "height": a.size,
                            "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": a.spp}},
        "integrator": {"type": "path", "max_depth": -1},
    })


def run_mitsuba(mi, scene, seed):
    t0, c0 = time.perf_counter(), time.process_time()
    img = np.array(mi.render(scene, spp=0, seed=seed), dtype=np.float64)[:, :, :3]
    return time.perf_counter() - t0, time.process_time() - c0, img


def run_gtubes(exe, path, eye, target, up, seed, a, tag, spp=None):
    hdr, depth = os.path.join(OUT, f"{tag}.npy"), os.path.join(OUT, f"{tag}.depth.npy")
    cmd = [exe, "render", path, "-o", os.path.join(OUT, f"{tag}.png"), "--renderer",
           "pathtracer", "--material", "diffuse", "--color", "0.5,0.5,0.5", "--light",
           "sky:uniform:1", "--max-depth", "1000", "--spp", str(spp or a.spp), "--size",
           f"{a.size}x{a.size}", "--threads", str(a.threads), "--seed", str(seed),
           "--camera-pos", ",".join(map(repr, map(float, eye))),
           "--camera-target", ",".join(map(repr, map(float, target))),
           "--camera-up", ",".join(map(repr, map(float, up))), "--fovy", str(a.fov),
           "--hdr", hdr, "--depth", depth]
    t0, c0 = time.perf_counter(), children_cpu()
    subprocess.run(cmd, check=True, capture_output=True)
    hit = np.isfinite(np.load(depth))
    # Interior tube pixels: the centre ray and those of the 4 neighbours hit. The whole pixel is
    # then tube, so the mask does not favour gtubes, whose sample 0 is the centre ray.
    inner = hit.copy()
    inner[1:-1, 1:-1] &= hit[:-2, 1:-1] & hit[2:, 1:-1] & hit[1:-1, :-2] & hit[1:-1, 2:]
    inner[[0, -1], :] = False
    inner[:, [0, -1]] = False
    return time.perf_counter() - t0, children_cpu() - c0, np.load(hdr).astype(np.float64), inner


def srgb8(x):
    x = np.clip(x, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (255 * s + 0.5).astype(np.uint8)


def main():
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", nargs="*", default=["demo"])
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--spp", type=int, default=256)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--view", type=vec, default=np.array([0.0, 0.0, 1.0]))
    p.add_argument("--fov", type=float, default=40.0)
    p.add_argument("--eye", type=vec)
    p.add_argument("--target", type=vec)
    p.add_argument("--gtubes", default=os.path.join(ROOT, "target", "release", "gtubes"))
    a = p.parse_args()
    if (a.eye is None) != (a.target is None):
        p.error("--eye and --target go together")
    if not os.path.exists(a.gtubes):
        p.error(f"{a.gtubes}: no release build (cargo build --release)")
    import drjit as dr
    import mitsuba as mi
    from PIL import Image
    mi.set_variant("scalar_rgb")
    dr.set_thread_count(a.threads)
    os.makedirs(OUT, exist_ok=True)
    log = open(os.path.join(ROOT, "benchsuite", "runs",
                            f"{datetime.date.today()}-vs-mitsuba.jsonl"), "a")
    for name in a.scenes:
        path = scene_file(a.gtubes, name)
        pts, parent = tubes_io.read(path)
        eye, target, up = camera(pts, a)
        with tempfile.TemporaryDirectory() as tmp:
            curves = os.path.join(tmp, "curves.txt")
            flat, offs = tubes_io.chains(parent)
            with open(curves, "w") as f:
                for c in range(len(offs) - 1):
                    for row in pts[flat[offs[c]:offs[c + 1]]].tolist():
                        f.write(" ".join(f"{v:.9g}" for v in row) + "\n")
                    f.write("\n")
            scene = mitsuba_scene(mi, curves, eye, target, up, a)
        rounds = []
        for r in range(a.rounds):
            # Alternate which program goes first, so a slow spell of the machine hits both.
            order = ["gtubes", "mitsuba"] if r % 2 == 0 else ["mitsuba", "gtubes"]
            res = {}
            for prog in order:
                if prog == "gtubes":
                    res[prog] = run_gtubes(a.gtubes, path, eye, target, up, r + 1, a, "gtubes")
                    res["gtubes1"] = run_gtubes(a.gtubes, path, eye, target, up, r + 1, a,
                                                "gtubes1", spp=1)
                else:
                    res[prog] = run_mitsuba(mi, scene, r + 1)
            gw, gc, gimg, mask = res["gtubes"]
            mw, mc, mimg = res["mitsuba"]
            g1w, g1c = res["gtubes1"][:2]
            # Render only: the fixed costs of the process cancel (a.spp > 1).
            grc = (gc - g1c) / max(a.spp - 1, 1)
            grw = (gw - g1w) / max(a.spp - 1, 1)
            row = {"scene": name, "gtubes": a.gtubes, "round": r, "size": a.size, "spp": a.spp,
                   "threads": a.threads, "gtubes_wall_s": gw, "gtubes_cpu_s": gc,
                   "mitsuba_wall_s": mw, "mitsuba_cpu_s": mc,
                   "gtubes_cpu_s_per_spp": gc / a.spp, "mitsuba_cpu_s_per_spp": mc / a.spp,
                   "speedup_cpu": mc / gc, "gtubes_1spp_wall_s": g1w, "gtubes_1spp_cpu_s": g1c,
                   "gtubes_render_cpu_s_per_spp": grc, "gtubes_render_wall_s_per_spp": grw,
                   "speedup_cpu_render": mc / a.spp / grc, "tube_pixels": int(mask.sum()),
                   "gtubes_mean_tubes": float(gimg[mask].mean()),
                   "mitsuba_mean_tubes": float(mimg[mask].mean()),
                   "gtubes_mean_all": float(gimg.mean()),
                   "mitsuba_mean_all": float(mimg.mean())}
            rounds.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
            print(f"{name} round {r}: gtubes {gc:.2f} CPU s ({gw:.2f} wall), Mitsuba {mc:.2f} "
                  f"CPU s ({mw:.2f} wall), {mc / gc:.2f}x; render only {grc:.5f} vs "
                  f"{mc / a.spp:.5f} CPU s per sample, {row['speedup_cpu_render']:.2f}x; "
                  f"mean over tubes "
                  f"{row['gtubes_mean_tubes']:.4f} vs {row['mitsuba_mean_tubes']:.4f}")
        diff = np.abs(gimg - mimg).mean(-1, keepdims=True).repeat(3, -1)
        pic = np.concatenate([srgb8(gimg), srgb8(mimg), srgb8(4 * diff)], axis=1)
        Image.fromarray(pic).save(os.path.join(OUT, f"{os.path.basename(name)}.png"))
        g = [x["gtubes_mean_tubes"] for x in rounds]
        m = [x["mitsuba_mean_tubes"] for x in rounds]
        spread = (max(g) - min(g)) if len(g) > 1 else float("nan")
        print(f"{name}: median speedup (Mitsuba CPU s / gtubes CPU s) "
              f"{statistics.median(x['speedup_cpu'] for x in rounds):.2f}x whole process, "
              f"{statistics.median(x['speedup_cpu_render'] for x in rounds):.2f}x render only "
              f"(gtubes {statistics.median(x['gtubes_render_cpu_s_per_spp'] for x in rounds):.5f}"
              f" CPU s per sample); CPU s per sample "
              f"gtubes {statistics.median(x['gtubes_cpu_s_per_spp'] for x in rounds):.4f}, "
              f"Mitsuba {statistics.median(x['mitsuba_cpu_s_per_spp'] for x in rounds):.4f}; "
              f"mean radiance over {rounds[0]['tube_pixels']} interior tube pixels gtubes "
              f"{statistics.median(g):.4f} (spread over seeds {spread:.4f}), Mitsuba "
              f"{statistics.median(m):.4f}; over the image "
              f"{statistics.median(x['gtubes_mean_all'] for x in rounds):.4f} vs "
              f"{statistics.median(x['mitsuba_mean_all'] for x in rounds):.4f}; picture {OUT}/{os.path.basename(name)}.png")


if __name__ == "__main__":
    main()
