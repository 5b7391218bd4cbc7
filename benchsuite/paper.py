#!/usr/bin/env python3
"""The paper's evaluation (Han, Wald, Usher et al., EuroVis 2019) on this machine, in one command.

    python3 benchsuite/paper.py [--quick] [--only table2,variants,mesh,scaling,transparency,layers]
    python3 benchsuite/paper.py --report benchsuite/runs/paper-DATE.jsonl   # tables again, no runs

Runs `gtubes bench --json` over datasets x renderers x variants, alternating with the Embree peer
(`../shared/peers/embree_bench`, copied to /tmp and built there) on the same scene files and
cameras (gtubes' camera is passed to Embree through `--print-camera`), and writes

  * benchsuite/runs/paper-<date>.jsonl: one JSON line per run (the bench JSON plus what ran),
  * docs/paper-report.md: the tables, the machine and the commit,
  * docs/img/paper-*.png: the figures (matplotlib).

Every number in the report is computed from the JSONL of the run. The machine is shared and
noisy (wall time swings 2-3x), so programs alternate within each round, CPU seconds per frame
(getrusage) and Mrays_cpu = rays / (cpu_s / threads) are reported beside wall time, and
comparisons are medians of per-round ratios.

Experiments (functions below, one per table or figure):
  table2        Table 2: frame time and Mrays/s per renderer (raycast, scivis, pathtracer) and
                Embree's primary rays; far and near cameras; memory per link and build time
  variants      Table 1: the implementation variants of crates/variants (`--variant`)
  mesh          Table 3: exact tubes vs their tessellation (`--mesh`): vtk12 at 1M links,
                the paper's quality at 100k links (at most)
  scaling       Fig. 10: build s, bytes/link, Mrays/s from 10K to 50M links, gtubes and Embree;
                its 1e8 and 1e9 points are read from benchsuite/runs/billion-*.jsonl (the rows of
                `benchsuite/billion.py`, both layouts where present), never re-run here
  transparency  Fig. 11: opaque scenes with --transparency off / exact / csg, ratio to off
  layers        Fig. 12: frame time against transparent layers per pixel (up to 6000), alpha 0.5

Needs numpy and matplotlib, Debian's libembree-dev and a C compiler, and a release build of
gtubes (looked up under $CARGO_TARGET_DIR, else target/; or $GTUBES). `--quick` is a smoke run
of everything at small sizes (about 10 minutes on 2 cores).
"""
import argparse
import datetime
import json
import os
import platform
import re
import shutil
import statistics
import struct
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS = os.path.normpath(os.path.join(ROOT, "..", "shared", "peers"))
SCENES = "/tmp/gtubes-paper-scenes"
EXPERIMENTS = ["table2", "variants", "mesh", "scaling", "transparency", "layers"]
VARIANTS = ["combined-onthefly", "combined-onthefly-scalar", "combined-precomputed",
            "separate-onthefly", "separate-precomputed", "shipped-render"]
# Fig. 12's camera: the layer stack (tubes along x, sheets of overlapping tubes at z = -3k) seen
# head-on from z = 9000; the narrow field of view keeps the 100-tube sheets filling the image
# down to the last layer (z = -9000).
LAYER_CAMERA = ["--camera-pos", "0,0,9000", "--camera-target", "0,0,0", "--camera-up", "0,1,0",
                "--fovy", "0.369"]


def config(quick):
    """Sizes, rounds and frames of the full run and of --quick."""
    if quick:
        return dict(size=512, frames=2, rounds=2, main_links=100_000,
                    mesh_vtk_links=100_000, mesh_paper_links=10_000,
                    scaling=[10_000, 100_000, 1_000_000], transp_links=100_000,
                    bundle=(2_000, 50), layers=[1, 10, 100, 1000], layer_size=32,
                    layer_rounds=1, timeout=300)
    return dict(size=1024, frames=3, rounds=3, main_links=1_000_000,
                mesh_vtk_links=1_000_000, mesh_paper_links=100_000,
                scaling=[10_000, 100_000, 1_000_000, 10_000_000, 50_000_000],
                transp_links=1_000_000, bundle=(10_000, 100),
                layers=[1, 10, 100, 300, 1000, 3000], layer_size=64, layer_rounds=2,
                timeout=1200)


# ---------------------------------------------------------------------------------- running

class Runner:
    def __init__(self, a, cfg, log):
        self.a, self.cfg, self.log = a, cfg, log
        target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
        self.gt = os.environ.get("GTUBES", os.path.join(target, "release", "gtubes"))
        if not os.path.exists(self.gt):
            sys.exit(f"{self.gt} missing: run `cargo build --release` first")
        self.emb = None
        self.threads = str(a.threads)

    def record(self, rec):
        with open(self.log, "a") as f:
            f.write(json.dumps(rec) + "\n")
        brief = {k: rec[k] for k in ("exp", "scene", "program", "renderer", "variant", "mode",
                                     "camera", "round", "cpu_s", "mrays_cpu", "error") if k in rec}
        print(json.dumps(brief), file=sys.stderr, flush=True)

    def embree(self):
        if self.emb is None:
            dst = "/tmp/gtubes-paper-peers"
            exe = os.path.join(dst, "embree_bench")
            if not os.path.exists(exe):
                shutil.rmtree(dst, ignore_errors=True)
                shutil.copytree(PEERS, dst)
                for dirpath, _, files in os.walk(dst):
                    os.chmod(dirpath, 0o755)
                    for f in files:
                        os.chmod(os.path.join(dirpath, f), 0o644)
                subprocess.run(["make", "-C", dst], check=True, capture_output=True)
            self.emb = exe
        return self.emb

    def gtubes(self, scene, *extra, size=None, frames=None, camera=False):
        """`gtubes bench SCENE ... --json`; with camera=True also the camera flags it printed."""
        size = size or self.cfg["size"]
        cmd = [self.gt, "bench", scene, "--size", f"{size}x{size}", "--frames",
               str(frames or self.cfg["frames"]), "--threads", self.threads, "--json", *extra]
        if camera:
            cmd.append("--print-camera")
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=self.cfg["timeout"])
        if p.returncode != 0:
            return {"error": f"exit {p.returncode}: {p.stderr.strip()[-300:]}"}
        d = json.loads(p.stdout.strip().splitlines()[-1])
        if camera:
            d["camera_flags"] = next(l for l in p.stderr.splitlines() if "--camera-pos" in l).split()
        return d

    def embree_run(self, scene, camera_flags, size=None, frames=None):
        """embree_bench on the same scene with gtubes' camera; bytes/link as vs_embree.py."""
        size = size or self.cfg["size"]
        f = dict(zip(camera_flags[0::2], camera_flags[1::2]))
        cmd = [self.embree(), scene, "-w", str(size), "-H", str(size), "--frames",
               str(frames or self.cfg["frames"]), "--threads", self.threads,
               "--eye", f["--camera-pos"], "--target", f["--camera-target"],
               "--up", f["--camera-up"], "--fov", f["--fovy"]]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=self.cfg["timeout"])
        except subprocess.TimeoutExpired:
            return {"error": "timeout"}
        if p.returncode != 0:
            why = "killed (out of memory?)" if p.returncode < 0 else f"exit {p.returncode}"
            return {"error": f"{why}: {p.stderr.strip()[-300:]}"}
        out = p.stdout
        d = json.loads(next(l for l in out.splitlines() if l.startswith("JSON "))[5:])
        nums = next(l for l in out.splitlines() if l.startswith("geometry ")).split("(")[1].split()
        segments, vertices = int(nums[0]), int(nums[2])
        d["bytes_per_link"] = (d["embree_bytes"] + 16 * vertices + 5 * segments) / d["links"]
        d["peak_rss_bytes"] = d["peak_rss_kib"] * 1024
        return d


def sh(cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def peer_scene(kind, links):
    """gen.py's neuron forest / varying-radius streamlines with exactly `links` links."""
    path = f"{SCENES}/{kind}_{links}.tubes"
    if not os.path.exists(path):
        os.makedirs(SCENES, exist_ok=True)
        sh([sys.executable, os.path.join(PEERS, "gen.py"), kind, "--links", str(links), "-o", path + ".tmp"])
        os.rename(path + ".tmp", path)
    return path


def bundle_scene(r, lines, steps, radius):
    path = f"{SCENES}/bundle_{lines}x{steps}_r{radius}.gtubes"
    if not os.path.exists(path):
        os.makedirs(SCENES, exist_ok=True)
        sh([r.gt, "generate", "bundle", "--lines", str(lines), "--steps", str(steps),
            "--radius", str(radius), "-o", path])
    return path


def layer_scene(k, n=100, radius=1.0, pitch=3.0, spacing=1.2):
    """Fig. 12's scene: k sheets one behind another along the view axis (z = 0, -3, -6, ...),
    each n straight tubes along x, radius 1, 1.2 apart in y, so neighbours overlap and a ray
    crosses each sheet's union once: 2 surfaces per sheet, 2k per pixel. Peer `.tubes` file."""
    import numpy as np
    path = f"{SCENES}/layers_{k}.tubes"
    if os.path.exists(path):
        return path
    os.makedirs(SCENES, exist_ok=True)
    half = spacing * n / 2
    y, z = np.meshgrid((np.arange(n) - (n - 1) / 2) * spacing, -pitch * np.arange(k))
    m = y.size
    pts = np.zeros(2 * m, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "<f4"), ("p", "<i4")])
    pts["x"][0::2], pts["x"][1::2] = -half, half
    for i in (0, 1):
        pts["y"][i::2], pts["z"][i::2] = y.ravel(), z.ravel()
    pts["r"] = radius
    pts["p"][0::2], pts["p"][1::2] = -1, np.arange(0, 2 * m, 2)
    with open(path, "wb") as f:
        f.write(b"TUBEPTS1" + struct.pack("<Q", 2 * m) + pts.tobytes())
    return path


# ------------------------------------------------------------------------------ experiments

def run_table2(r):
    """Table 2 (+ memory and build): per scene and camera, per round, gtubes raycast, Embree on
    the camera gtubes printed, scivis and the path tracer (one sample per pixel per frame)."""
    n = r.cfg["main_links"]
    for kind in ["neuron", "stream-var"]:
        scene = peer_scene(kind, n)
        for rnd in range(r.a.rounds):
            for cam in ["far", "near"]:
                # The paper's far camera is the peers' bounding-sphere fit (`--camera-preset
                # peers`); gtubes' own `far` is the tighter fit of images.
                preset = "peers" if cam == "far" else cam
                g = r.gtubes(scene, "--camera-preset", preset, camera=True)
                progs = [("embree", lambda: r.embree_run(scene, g["camera_flags"]))]
                for ren in ["scivis", "pathtracer"]:
                    progs.append((ren, lambda ren=ren: r.gtubes(scene, "--camera-preset", preset, "--renderer", ren)))
                if rnd % 2:
                    progs.reverse()
                base = dict(exp="table2", scene=kind, links=n, camera=cam, round=rnd)
                r.record({**g, **base, "program": "gtubes", "renderer": "raycast"})
                for name, fn in progs:
                    prog, ren = ("embree", "raycast") if name == "embree" else ("gtubes", name)
                    r.record({**fn(), **base, "program": prog, "renderer": ren})


def run_variants(r):
    """Table 1: the variants through one ray caster (`--variant`), order rotated per round."""
    n = r.cfg["main_links"]
    for kind in ["neuron", "stream-var"]:
        scene = peer_scene(kind, n)
        for rnd in range(r.a.rounds):
            k = rnd % len(VARIANTS)
            for v in VARIANTS[k:] + VARIANTS[:k]:
                extra = [] if v == "shipped-render" else ["--variant", v]
                r.record({**r.gtubes(scene, *extra), **dict(exp="variants", scene=kind, links=n,
                                                             round=rnd, program="gtubes", variant=v)})


def run_mesh(r):
    """Table 3: tubes and their mesh one after the other; vtk12 at 1M, paper at <= 100k."""
    cases = [(kind, r.cfg["mesh_vtk_links"], "vtk12") for kind in ["neuron", "stream-var"]]
    cases += [(kind, r.cfg["mesh_paper_links"], "paper") for kind in ["neuron", "stream-var"]]
    for kind, n, q in cases:
        scene = peer_scene(kind, n)
        rounds = 1 if q == "paper" else min(r.a.rounds, 2)   # the paper mesh takes minutes
        for rnd in range(rounds):
            for prog in (["tubes", "mesh"] if rnd % 2 == 0 else ["mesh", "tubes"]):
                extra = ["--mesh", "--quality", q] if prog == "mesh" else []
                r.record({**r.gtubes(scene, *extra), **dict(exp="mesh", scene=kind, links=n,
                                                             quality=q, round=rnd, program=prog)})


def run_scaling(r):
    """Fig. 10: neuron forests from 10K links up, gtubes and Embree alternated."""
    for n in r.cfg["scaling"]:
        try:
            scene = peer_scene("neuron", n)
        except (subprocess.CalledProcessError, MemoryError) as e:
            r.record(dict(exp="scaling", scene="neuron", links=n, program="gen.py", error=str(e)[-300:]))
            continue
        rounds = 1 if n >= 20_000_000 else r.a.rounds
        embree_failed = False
        for rnd in range(rounds):
            g = r.gtubes(scene, camera=True)
            base = dict(exp="scaling", scene="neuron", links=n, round=rnd)
            r.record({**g, **base, "program": "gtubes"})
            if "error" not in g and not embree_failed:
                e = r.embree_run(scene, g["camera_flags"])
                embree_failed = "error" in e
                r.record({**e, **base, "program": "embree"})
        if n >= 20_000_000:          # free the disk: 20 B per point
            os.remove(scene)


def run_transparency(r):
    """Fig. 11: opaque scenes with --transparency off / exact / csg (near camera: the dense
    middle), order rotated per round; a DTI-like bundle at two radii and a neuron forest."""
    lines, steps = r.cfg["bundle"]
    scenes = [(f"bundle r=0.05", bundle_scene(r, lines, steps, 0.05)),
              (f"bundle r=0.2", bundle_scene(r, lines, steps, 0.2)),
              ("neuron", peer_scene("neuron", r.cfg["transp_links"]))]
    modes = ["off", "exact", "csg"]
    for name, scene in scenes:
        for rnd in range(r.a.rounds):
            k = rnd % 3
            for m in modes[k:] + modes[:k]:
                d = r.gtubes(scene, "--camera-preset", "near", "--transparency", m)
                r.record({**d, **dict(exp="transparency", scene=name, round=rnd, program="gtubes", mode=m)})


def run_layers(r):
    """Fig. 12: alpha 0.5, random colours, k sheets = 2k surfaces per pixel (checked with
    `gtubes render --surface-count`), exact and csg alternated."""
    import numpy as np
    size = r.cfg["layer_size"]
    for k in r.cfg["layers"]:
        scene = layer_scene(k)
        counts = f"{SCENES}/counts_{k}.npy"
        sh([r.gt, "render", scene, "-o", f"{SCENES}/layers_{k}.png", "--size", "32x32",
            "--threads", r.threads, *LAYER_CAMERA, "--opacity", "0.5", "--color-by", "line",
            "--surface-count", counts])
        c = np.load(counts)
        layers = dict(layers_min=float(c.min()), layers_median=float(np.median(c)), layers_max=float(c.max()))
        for rnd in range(r.cfg["layer_rounds"]):
            for m in (["exact", "csg"] if rnd % 2 == 0 else ["csg", "exact"]):
                d = r.gtubes(scene, *LAYER_CAMERA, "--opacity", "0.5", "--color-by", "line",
                             "--transparency", m, size=size, frames=1)
                r.record({**d, **layers, **dict(exp="layers", sheets=k, round=rnd, program="gtubes", mode=m)})


# ---------------------------------------------------------------------------------- report

def med(rows, key):
    v = [x[key] for x in rows if x.get(key) is not None]
    return statistics.median(v) if v else None


def ratio(num, den, key):
    """Median of per-round ratios num/den of `key` (rows paired by round)."""
    d = {x["round"]: x[key] for x in den if key in x}
    v = [x[key] / d[x["round"]] for x in num if key in x and x["round"] in d and d[x["round"]]]
    return statistics.median(v) if v else None


def f(x, fmt=".3f", suffix=""):
    return "–" if x is None else f"{x:{fmt}}{suffix}"


def sel(recs, **kw):
    return [x for x in recs if all(x.get(k) == v for k, v in kw.items()) and "error" not in x]


def scene_label(kind, links):
    return f"{kind}, {links:,} links"


def report_table2(recs, out):
    rs = [x for x in recs if x["exp"] == "table2"]
    if not rs:
        return
    thr = rs[0].get("threads", 2)
    out.append("## Table 2: renderers, frame time and Mrays/s\n")
    out.append(f"`gtubes bench SCENE --renderer R --camera-preset peers|near` (one sample per pixel per "
               f"frame; scivis: 1 primary + 1 shadow + 1 AO ray, the default lights), "
               f"{rs[0]['width']}×{rs[0]['height']}, {thr} threads; Embree's `embree_bench` "
               "(round linear curves, primary rays) on the camera gtubes printed, alternated in "
               "every round. fps (CPU) = threads / CPU seconds per frame: what idle cores would "
               "give. Medians over rounds; ratio = median of the per-round ratios.\n")
    out.append("| scene | camera | renderer | frame s (wall) | cpu s / frame | fps (CPU) | Mrays_cpu | hits | vs gtubes raycast (fps CPU) |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    keys = sorted({(x["scene"], x["links"]) for x in rs}, key=lambda k: k[0])
    for kind, n in keys:
        for cam in ["far", "near"]:
            base = sel(rs, scene=kind, camera=cam, program="gtubes", renderer="raycast")
            for prog, ren in [("gtubes", "raycast"), ("embree", "raycast"), ("gtubes", "scivis"), ("gtubes", "pathtracer")]:
                rows = sel(rs, scene=kind, camera=cam, program=prog, renderer=ren)
                if not rows:
                    continue
                for x in rows:
                    x["fps_cpu"] = thr / x["cpu_s"]
                for x in base:
                    x["fps_cpu"] = thr / x["cpu_s"]
                name = "Embree 3 primary rays" if prog == "embree" else ren
                rt = ratio(rows, base, "fps_cpu")
                out.append(f"| {scene_label(kind, n)} | {cam} | {name} | {f(med(rows, 'frame_s'), '.4f')} "
                           f"| {f(med(rows, 'cpu_s'), '.4f')} | {f(med(rows, 'fps_cpu'), '.2f')} "
                           f"| {f(med(rows, 'mrays_cpu'), '.2f')} | {int(med(rows, 'hits')):,} | {f(rt, '.2f', '×')} |")
    out.append("")
    out.append("### Memory per link and build time (same runs, ray caster vs Embree)\n")
    out.append("gtubes: 20 B per point + BVH (`bytes_per_link` of the bench JSON). Embree: its own "
               "allocations after the build (memory monitor) + 16-B vertices (branch points "
               "duplicated per chain) + 5 B of index and flags per segment. Build s is wall time "
               "(gtubes' CPU time beside it).\n")
    out.append("| scene | program | bytes/link | build s (wall) | build CPU s | peak RSS MB | gtubes / Embree: bytes | build (wall) | Mrays_cpu (far) | Mrays_cpu (near) |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for kind, n in keys:
        g = sel(rs, scene=kind, program="gtubes", renderer="raycast")
        e = sel(rs, scene=kind, program="embree")
        gf, ef = [x for x in g if x["camera"] == "far"], [x for x in e if x["camera"] == "far"]
        gn, en = [x for x in g if x["camera"] == "near"], [x for x in e if x["camera"] == "near"]
        out.append(f"| {scene_label(kind, n)} | gtubes | {f(med(g, 'bytes_per_link'), '.1f')} | {f(med(g, 'build_s'))} "
                   f"| {f(med(g, 'build_cpu_s'))} | {f(med(g, 'peak_rss_bytes') / 1e6, '.0f')} "
                   f"| {f(ratio(gf, ef, 'bytes_per_link'), '.2f', '×')} | {f(ratio(gf, ef, 'build_s'), '.2f', '×')} "
                   f"| {f(ratio(gf, ef, 'mrays_cpu'), '.2f', '×')} | {f(ratio(gn, en, 'mrays_cpu'), '.2f', '×')} |")
        if e:
            out.append(f"| {scene_label(kind, n)} | Embree | {f(med(e, 'bytes_per_link'), '.1f')} | {f(med(e, 'build_s'))} "
                       f"| – | {f(med(e, 'peak_rss_bytes') / 1e6, '.0f')} | | | | |")
    out.append("")


def report_variants(recs, out):
    rs = [x for x in recs if x["exp"] == "variants"]
    if not rs:
        return
    thr = rs[0].get("threads", 2)
    for x in rs:
        x["fps_cpu"] = thr / x["cpu_s"]
    out.append("## Table 1: implementation variants\n")
    out.append("`gtubes bench SCENE --variant V` (crates/variants; every variant, the shipped one "
               "included, through the shipped renderers' tile loop, monomorphised per variant "
               "(`Traceable`); `shipped-render` = `gtubes bench` without --variant, the same "
               "loop over the same scene, so it reads as `combined-onthefly`), order rotated "
               "each round. Only the shipped "
               "`combined-onthefly` has the SIMD link kernel; `combined-onthefly-scalar` is its "
               "scalar twin, the fair baseline for the other (scalar) variants.\n")
    out.append("| scene | variant | fps (CPU) | fps (wall) | vs shipped | vs shipped scalar | bytes/link | build s | BVH primitives | hits |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for kind, n in sorted({(x["scene"], x["links"]) for x in rs}):
        base = sel(rs, scene=kind, variant="combined-onthefly")
        scal = sel(rs, scene=kind, variant="combined-onthefly-scalar")
        for v in VARIANTS:
            rows = sel(rs, scene=kind, variant=v)
            if not rows:
                continue
            out.append(f"| {scene_label(kind, n)} | `{v}` | {f(med(rows, 'fps_cpu'), '.2f')} | {f(med(rows, 'fps'), '.2f')} "
                       f"| {f(ratio(rows, base, 'fps_cpu'), '.2f', '×')} | {f(ratio(rows, scal, 'fps_cpu'), '.2f', '×')} "
                       f"| {f(med(rows, 'bytes_per_link'), '.1f')} | {f(med(rows, 'build_s'))} "
                       f"| {rows[0]['bvh_primitives']:,} | {rows[0]['hits']:,} |")
    out.append("")


def report_mesh(recs, out):
    rs = [x for x in recs if x["exp"] == "mesh"]
    if not rs:
        return
    out.append("## Table 3: tubes vs tessellation\n")
    out.append("`gtubes bench SCENE` against `gtubes bench SCENE --mesh --quality Q` (the same "
               "tubes tessellated, every vertex on the exact surface; same BVH builder, ray caster, "
               "camera). `vtk12`: 12 sides, 24 triangles per link (VTK's tube filter); `paper`: 32 "
               "sides with caps and 960-triangle spheres (the paper's counts), run only at ≤100k "
               "links (1M would be ~1.1 G triangles). Mesh bytes/link = positions + indices + BVH. "
               "Build = BVH build + tessellation, wall.\n")
    out.append("| scene | program | triangles | bytes/link | build s | cpu s / frame | Mrays_cpu | peak RSS MB | mesh / tubes: memory | CPU per frame |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for kind, n, q in sorted({(x["scene"], x["links"], x["quality"]) for x in rs}, key=lambda k: (-k[1], k[0])):
        t = sel(rs, scene=kind, links=n, quality=q, program="tubes")
        m = sel(rs, scene=kind, links=n, quality=q, program="mesh")
        for x in m:
            x["build_total_s"] = x["build_s"] + x.get("tessellate_s", 0)
        for x in t:
            x["build_total_s"] = x["build_s"]
        for name, rows in [("tubes", t), (f"mesh `{q}`", m)]:
            if not rows:
                continue
            tri = f"{med(rows, 'triangles'):,.0f}" if rows[0].get("triangles") else "–"
            rat = (f"{f(ratio(m, t, 'bytes_per_link'), '.1f', '×')} | {f(ratio(m, t, 'cpu_s'), '.2f', '×')}"
                   if name != "tubes" else " | ")
            out.append(f"| {scene_label(kind, n)} | {name} | {tri} | {f(med(rows, 'bytes_per_link'), ',.1f')} "
                       f"| {f(med(rows, 'build_total_s'), '.2f')} | {f(med(rows, 'cpu_s'), '.4f')} "
                       f"| {f(med(rows, 'mrays_cpu'), '.2f')} | {f(med(rows, 'peak_rss_bytes') / 1e6, ',.0f')} | {rat} |")
    out.append("")


BILLION_MACHINE = "not logged in the row (docs/scene-format.md: this 2-core, 24 GiB AMD EPYC)"


def billion_rows(runs=os.path.join(ROOT, "benchsuite", "runs")):
    """The rows of benchsuite/billion.py (billion-DATE.jsonl) that have frames, with their date
    (from the file name), layout (rows before `--layout` are f32) and machine."""
    rows = []
    for name in sorted(os.listdir(runs)):
        m = re.fullmatch(r"billion-(\d{4}-\d{2}-\d{2})\.jsonl", name)
        if not m:
            continue
        for line in open(os.path.join(runs, name)):
            x = json.loads(line)
            if "raycast_1024x1024" not in x:
                continue
            rows.append({**x, "date": m.group(1), "layout": x.get("layout", "f32"),
                         "machine": x.get("machine") or BILLION_MACHINE})
    return sorted(rows, key=lambda x: (x["links"], x["layout"], x["date"]))


def report_billion(rows, out):
    """Fig. 10's large points: the billion.py rows as they were measured."""
    out.append("From 1e8 links up the points are `benchsuite/billion.py` runs, read from "
               "`benchsuite/runs/billion-*.jsonl` and not re-run: another scene (`gtubes assemble` "
               "of copies of the 110,809-link snudda neuron on a grid), built with the "
               "bounded-memory build into a `.gtscene` and rendered memory-mapped, ray caster at "
               "1024² with the fitted camera; CPU seconds per frame are over 2 threads. Embree "
               "was not run (it needs 57–76 B per link: 6–8 GB at 1e8, 57–76 GB at 1e9).\n")
    out.append("| links | layout | date | build s (wall) | build CPU s | build peak RSS MB | bytes/link "
               "| .gtscene GB | load s | cpu s / frame | Mrays_cpu | peak RSS MB | hits | machine |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for x in rows:
        v = x["raycast_1024x1024"]
        out.append(f"| {x['links']:,} | {x['layout']} | {x['date']} | {f(x.get('build_s'), '.0f')} "
                   f"| {f(x.get('build_cpu_s'), '.0f')} | {f(x['build_rss'] / 1e6, ',.0f')} "
                   f"| {f(x['bytes_per_link'], '.1f')} | {f(x['gtscene_bytes'] / 1e9, '.2f')} "
                   f"| {f(v['load_s'], '.2f')} | {f(v['cpu_s_per_frame'], '.4f')} "
                   f"| {f(v['mrays_per_cpu_s'], '.2f')} | {f(v['peak_rss'] / 1e6, ',.0f')} "
                   f"| {v['hits']:,} | {x['machine']} |")
    out.append("")


def report_scaling(recs, out, img, billion=None):
    rs = [x for x in recs if x["exp"] == "scaling"]
    if not rs:
        return
    billion = billion_rows() if billion is None else billion
    out.append("## Fig. 10: scaling with the number of links\n")
    out.append("`gen.py neuron --links N` forests (the forest's box grows with N), fitted camera, "
               "gtubes and Embree alternated on the same file and camera.\n")
    out.append("| links | program | build s (wall) | build CPU s | bytes/link | cpu s / frame | Mrays_cpu | peak RSS MB | hits | gtubes / Embree Mrays_cpu |")
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    sizes = sorted({x["links"] for x in rs})
    series = {"gtubes": [], "embree": []}
    notes = []
    for n in sizes:
        g, e = sel(rs, links=n, program="gtubes"), sel(rs, links=n, program="embree")
        for x in rs:
            if x["links"] == n and "error" in x:
                notes.append(f"* {n:,} links, {x['program']}: **failed**: {x['error']}")
        for prog, rows in [("gtubes", g), ("embree", e)]:
            if not rows:
                continue
            series[prog].append((n, med(rows, "build_s"), med(rows, "bytes_per_link"), med(rows, "mrays_cpu")))
            rt = f(ratio(g, e, "mrays_cpu"), ".2f", "×") if prog == "gtubes" else ""
            out.append(f"| {n:,} | {'gtubes' if prog == 'gtubes' else 'Embree'} | {f(med(rows, 'build_s'))} "
                       f"| {f(med(rows, 'build_cpu_s'))} | {f(med(rows, 'bytes_per_link'), '.1f')} "
                       f"| {f(med(rows, 'cpu_s'), '.4f')} | {f(med(rows, 'mrays_cpu'), '.2f')} "
                       f"| {f(med(rows, 'peak_rss_bytes') / 1e6, ',.0f')} | {int(med(rows, 'hits')):,} | {rt} |")
        if g and not e and not any(x["links"] == n and x["program"] == "embree" for x in rs):
            notes.append(f"* {n:,} links: Embree not run (an earlier round failed)")
    out.append("")
    out.extend(notes)
    if notes:
        out.append("")
    if billion:
        report_billion(billion, out)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for prog, pts in series.items():
        if not pts:
            continue
        n = [p[0] for p in pts]
        for i, (k, lab) in enumerate([(1, "build s (wall)"), (2, "bytes / link"), (3, "Mrays_cpu")]):
            ax[i].plot(n, [p[k] for p in pts], "o-", label="gtubes" if prog == "gtubes" else "Embree 3")
            ax[i].set_xscale("log"); ax[i].set_xlabel("links"); ax[i].set_title(lab)
    for layout, mark in [("f32", "s"), ("compact", "D")]:
        pts = [x for x in billion if x["layout"] == layout]
        if not pts:
            continue
        n = [x["links"] for x in pts]
        vals = [[x["build_s"] for x in pts], [x["bytes_per_link"] for x in pts],
                [x["raycast_1024x1024"]["mrays_per_cpu_s"] for x in pts]]
        for i, v in enumerate(vals):
            ax[i].plot(n, v, mark, label=f"gtubes {layout}, billion.py (assembled neurons)")
    ax[0].set_yscale("log"); ax[2].set_yscale("log"); ax[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(os.path.join(img, "paper-fig10-scaling.png"), dpi=110)
    plt.close(fig)
    out.append("![Fig. 10](img/paper-fig10-scaling.png)\n")


def report_transparency(recs, out, img):
    rs = [x for x in recs if x["exp"] == "transparency"]
    if not rs:
        return
    out.append("## Fig. 11: cost of the transparency machinery on opaque scenes\n")
    out.append("Opaque scenes (opacity 1) rendered with `--transparency off` (plain first hit), "
               "`exact` (the sweep with early termination: stops at the first opaque surface) and "
               "`csg` (the paper's reference traversal: every interval collected and sorted); "
               "near camera (the dense middle). Ratio = median of per-round CPU-time ratios to `off`.\n")
    out.append("| scene | links | mode | cpu s / frame | Mrays_cpu | hits | CPU time / off |")
    out.append("|---|---|---|---|---|---|---|")
    bars = []
    for name in sorted({x["scene"] for x in rs}):
        off = sel(rs, scene=name, mode="off")
        for m in ["off", "exact", "csg"]:
            rows = sel(rs, scene=name, mode=m)
            if not rows:
                continue
            rt = ratio(rows, off, "cpu_s")
            bars.append((name, m, rt))
            out.append(f"| {name} | {rows[0]['links']:,} | `{m}` | {f(med(rows, 'cpu_s'), '.4f')} "
                       f"| {f(med(rows, 'mrays_cpu'), '.2f')} | {int(med(rows, 'hits')):,} | {f(rt, '.2f', '×')} |")
    out.append("")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = sorted({b[0] for b in bars})
    fig, ax = plt.subplots(figsize=(7, 3.8))
    w = 0.27
    for i, m in enumerate(["off", "exact", "csg"]):
        vals = [next((b[2] for b in bars if b[0] == nm and b[1] == m), 0) or 0 for nm in names]
        ax.bar([j + (i - 1) * w for j in range(len(names))], vals, w, label=m)
    ax.set_xticks(range(len(names)), names); ax.set_yscale("log")
    ax.set_ylabel("CPU time per frame / first hit (off)"); ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(img, "paper-fig11-transparency.png"), dpi=110)
    plt.close(fig)
    out.append("![Fig. 11](img/paper-fig11-transparency.png)\n")


def report_layers(recs, out, img):
    rs = [x for x in recs if x["exp"] == "layers"]
    if not rs:
        return
    size = rs[0].get("width")
    out.append("## Fig. 12: frame time against transparent layers per pixel\n")
    out.append(f"K sheets of overlapping straight tubes one behind another along the view axis "
               f"(`layer_scene` in the script), opacity 0.5, `--color-by line`, {size}×{size} "
               f"pixels, head-on camera. Layers per pixel measured with `gtubes render "
               f"--surface-count` (32×32) at every K. `exact` composites front to back and stops "
               f"once the remaining transmittance is negligible; `csg` collects and sorts every "
               f"interval.\n")
    out.append("| sheets | layers per pixel (min / median / max) | links | exact: cpu s / frame | csg: cpu s / frame | csg / exact |")
    out.append("|---|---|---|---|---|---|")
    pts = {"exact": [], "csg": []}
    for k in sorted({x["sheets"] for x in rs}):
        ex, cs = sel(rs, sheets=k, mode="exact"), sel(rs, sheets=k, mode="csg")
        x0 = (ex or cs or [x for x in rs if x["sheets"] == k])[0]
        lay = x0["layers_median"]
        for m, rows in [("exact", ex), ("csg", cs)]:
            if rows:
                pts[m].append((lay, med(rows, "cpu_s")))
        out.append(f"| {k:,} | {x0['layers_min']:.0f} / {lay:.0f} / {x0['layers_max']:.0f} | {x0.get('links', 0):,} "
                   f"| {f(med(ex, 'cpu_s'), '.4f')} | {f(med(cs, 'cpu_s'), '.4f')} | {f(ratio(cs, ex, 'cpu_s'), '.1f', '×')} |")
    out.append("")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for m, p in pts.items():
        if p:
            ax.plot([q[0] for q in p], [q[1] for q in p], "o-", label=f"--transparency {m}")
    ax.set_xscale("log"); ax.set_yscale("log")
    ax.set_xlabel("transparent layers per pixel"); ax.set_ylabel(f"CPU s per frame ({size}×{size})")
    ax.legend(); fig.tight_layout()
    fig.savefig(os.path.join(img, "paper-fig12-layers.png"), dpi=110)
    plt.close(fig)
    out.append("![Fig. 12](img/paper-fig12-layers.png)\n")


def machine_info():
    def cmd(c):
        try:
            return subprocess.run(c, capture_output=True, text=True, shell=True).stdout.strip()
        except OSError:
            return ""
    lscpu = cmd("lscpu")
    model = re.search(r"Model name:\s*(.*)", lscpu)
    mem = cmd("free -g | awk '/Mem:/ {print $2}'")
    flags = re.search(r"Flags:\s*(.*)", lscpu)
    isa = [x for x in ["avx512f", "avx2", "sse4_2"] if flags and x in flags.group(1).split()]
    caches = "; ".join(f"{k} {v.strip()}" for k, v in re.findall(r"(L[23]) cache:\s*(.*)", lscpu))
    return dict(cpu=model.group(1) if model else platform.processor(), cores=os.cpu_count(),
                isa=" ".join(isa), caches=caches,
                mem_gib=mem, kernel=platform.release(),
                commit=cmd(f"git -C {ROOT} rev-parse --short HEAD"),
                dirty=bool(cmd(f"git -C {ROOT} status --porcelain --untracked-files=no")),
                load=os.getloadavg(), date=datetime.datetime.now().isoformat(timespec="seconds"),
                embree=cmd("dpkg-query -W -f '${Version}' libembree-dev"))


def write_report(log, path, img):
    recs = [json.loads(l) for l in open(log)]
    metas = [x for x in recs if x.get("exp") == "meta"]
    ends = [x for x in recs if x.get("exp") == "end"]
    meta, end = (metas or [{}])[0], (ends or [{}])[-1]
    recs = [x for x in recs if x.get("exp") not in ("meta", "end")]
    os.makedirs(img, exist_ok=True)
    sessions = [f"| run {i + 1} | {m.get('date')}: `{m.get('only') or 'all'}`, {m.get('threads')} threads, "
                f"{m.get('size')}² pixels, {m.get('frames')} frames per run after a warm-up, "
                f"{m.get('rounds')} rounds; commit {m.get('commit')}"
                f"{' (with uncommitted changes)' if m.get('dirty') else ''}; load average at start "
                f"{', '.join(f'{l:.2f}' for l in m.get('load', []))} |" for i, m in enumerate(metas)]
    out = ["# gtubes: the paper's evaluation on this machine\n",
           "Generated by `python3 benchsuite/paper.py" + (" --quick" if meta.get("quick") else "") +
           f"` into `{os.path.relpath(log, ROOT)}` (every number below is computed from that "
           "log; `python3 benchsuite/paper.py --report LOG` rebuilds this page).\n",
           "| | |", "|---|---|",
           f"| machine | {meta.get('cpu')}, {meta.get('cores')} cores ({meta.get('isa')}; {meta.get('caches')}), {meta.get('mem_gib')} GiB, Linux {meta.get('kernel')} |",
           f"| date | {meta.get('date')} to {end.get('date', '?')} ({f(sum(e.get('elapsed_s', 0) for e in ends) / 60, '.0f')} min of runs) |",
           f"| Embree | libembree-dev {meta.get('embree')} |",
           *sessions,
           "",
           "The machine is shared and noisy (wall time swings 2–3× between runs): compare CPU "
           "seconds per frame (`cpu_s`, getrusage) and `Mrays_cpu` = rays / (cpu_s / threads), and "
           "the medians of per-round ratios, which pair runs made next to each other.\n"]
    notes = " ".join(m["notes"] for m in metas if m.get("notes"))
    if notes:
        out += [f"**Notes on this run.** {notes}\n"]
    report_table2(recs, out)
    report_variants(recs, out)
    report_mesh(recs, out)
    report_scaling(recs, out, img)
    report_transparency(recs, out, img)
    report_layers(recs, out, img)
    with open(path, "w") as fh:
        fh.write("\n".join(out) + "\n")
    print(f"wrote {path}", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small sizes, 2 rounds (~10 minutes)")
    p.add_argument("--only", help="comma-separated subset of " + ",".join(EXPERIMENTS))
    p.add_argument("--rounds", type=int, help="rounds (default 3, --quick 2)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--scaling", help="comma-separated link counts for Fig. 10 (overrides the default)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one setting of config() (e.g. mesh_paper_links=30000)")
    p.add_argument("--notes", help="a sentence for the report (e.g. what was shrunk)")
    p.add_argument("--log", help="append to this JSONL (default benchsuite/runs/paper-<date>[-quick].jsonl)")
    p.add_argument("--output", default=os.path.join(ROOT, "docs", "paper-report.md"))
    p.add_argument("--report", metavar="LOG", help="write the report of an earlier run, run nothing")
    a = p.parse_args()
    img = os.path.join(os.path.dirname(os.path.abspath(a.output)), "img")
    if a.report:
        return write_report(a.report, a.output, img)
    cfg = config(a.quick)
    a.rounds = a.rounds or cfg["rounds"]
    for kv in a.set:
        k, v = kv.split("=", 1)
        cfg[k] = json.loads(v)
    if a.scaling:
        cfg["scaling"] = [int(float(s)) for s in a.scaling.split(",")]
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    log = a.log or os.path.join(ROOT, "benchsuite", "runs",
                                f"paper-{datetime.date.today()}{'-quick' if a.quick else ''}.jsonl")
    if os.path.exists(log) and not a.log:
        os.remove(log)
    r = Runner(a, cfg, log)
    t0 = time.time()
    r.record(dict(exp="meta", quick=a.quick, only=a.only or ",".join(EXPERIMENTS), threads=a.threads, rounds=a.rounds, notes=a.notes,
                  **{k: cfg[k] for k in ("size", "frames")}, config=cfg, **machine_info()))
    for name in (a.only.split(",") if a.only else EXPERIMENTS):
        print(f"== {name} ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
        globals()[f"run_{name}"](r)
    r.record(dict(exp="end", elapsed_s=time.time() - t0,
                  date=datetime.datetime.now().isoformat(timespec="seconds")))
    write_report(log, a.output, img)


if __name__ == "__main__":
    main()
