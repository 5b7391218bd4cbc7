#!/usr/bin/env python3
"""Transparency side by side with Embree's all-hit traversal (issue 5), on the same scenes,
camera and thread count, alternating the programs; medians and medians of ratios.

    python3 benchsuite/vs_embree_allhit.py [--rounds 3] [--size 1024] [--threads 2]

Embree has no transparency of its own; what an Embree application does is the all-hit idiom:
a context filter function that records each hit and rejects it, so the ray runs to its end.
`embree_allhit.patch` adds that as `--allhit` to a copy of the peer harness (built in /tmp; the
peer sources are read-only). It reports every hit Embree finds, interior ones included (round
linear curves clean up caps only between unbranched neighbours), beside gtubes' count of the
union's exterior surfaces (`--surface-count`). Timed: Embree all-hit; gtubes `csg` (the paper's
collect-everything traversal) and `exact` at opacity 0.5 (early termination) and 0.02 (almost
none). Scenes: the peers' 1M-link neuron, and a dense 1M-link DTI-like bundle.
Writes JSON lines to benchsuite/runs/<date>-allhit.jsonl.
"""
import argparse
import datetime
import json
import os
import shutil
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS = os.path.join(ROOT, "..", "shared", "peers")
GTUBES = os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
                      "release", "gtubes")


def sh(cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def embree_allhit_bin():
    dst = "/tmp/gtubes-peers-allhit"
    exe = os.path.join(dst, "embree_bench")
    if not os.path.exists(exe):
        shutil.rmtree(dst, ignore_errors=True)
        shutil.copytree(PEERS, dst)
        for dirpath, _, files in os.walk(dst):
            os.chmod(dirpath, 0o755)
            for f in files:
                os.chmod(os.path.join(dirpath, f), 0o644)
        subprocess.run(["patch", "-d", dst, "-p0", "embree_bench.c",
                        os.path.join(ROOT, "benchsuite", "embree_allhit.patch")], check=True,
                       capture_output=True)
        sh(["make", "-C", dst])
    return exe


def scenes():
    d = "/tmp/gtubes-scenes"
    os.makedirs(d, exist_ok=True)
    neuron = os.path.join(d, "neuron_1000000.tubes")
    if not os.path.exists(neuron):
        sh([sys.executable, os.path.join(PEERS, "gen.py"), "neuron", "--links", "1000000",
            "-o", neuron])
    bundle = os.path.join(d, "bundle_1m_r0.1.tubes")
    if not os.path.exists(bundle):
        g = bundle.replace(".tubes", ".gtubes")
        sh([GTUBES, "generate", "bundle", "--lines", "20000", "--steps", "50", "--radius", "0.1",
            "-o", g])
        sh([GTUBES, "convert", g, bundle])
    return {"neuron": neuron, "bundle": bundle}


def embree(exe, path, a):
    out = sh([exe, path, "-w", str(a.size), "-H", str(a.size), "--frames", str(a.frames),
              "--threads", str(a.threads), "--allhit"])
    return json.loads(next(l for l in out.splitlines() if l.startswith("JSON "))[5:])


def gtubes(path, a, mode, opacity):
    out = sh([GTUBES, "bench", path, "--size", f"{a.size}x{a.size}", "--frames", str(a.frames),
              "--threads", str(a.threads), "--transparency", mode, "--opacity", str(opacity),
              "--json"])
    return json.loads(out)


def surfaces(path, a):
    npy = "/tmp/gtubes-allhit-counts.npy"
    sh([GTUBES, "render", path, "-o", "/tmp/gtubes-allhit.png", "--size", f"{a.size}x{a.size}",
        "--surface-count", npy, "--opacity", "0.5", "--threads", str(a.threads)])
    import numpy as np
    return float(np.load(npy).mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    exe = embree_allhit_bin()
    log = open(os.path.join(ROOT, "benchsuite", "runs",
                            f"{datetime.date.today()}-allhit.jsonl"), "a")
    runs = {}
    programs = [("embree-allhit", None, None), ("gtubes-csg-0.5", "csg", 0.5),
                ("gtubes-exact-0.5", "exact", 0.5), ("gtubes-exact-0.02", "exact", 0.02)]
    for name, path in scenes().items():
        count = surfaces(path, a)
        for r in range(a.rounds):
            order = programs[r % len(programs):] + programs[:r % len(programs)]
            for prog, mode, op in order:
                d = embree(exe, path, a) if mode is None else gtubes(path, a, mode, op)
                d.update(scene=name, program=prog, round=r, gtubes_surfaces_per_ray=count)
                log.write(json.dumps(d) + "\n")
                log.flush()
                runs.setdefault((name, prog), []).append(d)
                print(name, prog, r, f"cpu_s {d['cpu_s']:.3f}", file=sys.stderr)
    print("| scene | program | surfaces/ray | cpu_s/frame | Mrays_cpu | vs Embree all-hit |")
    print("|---|---|---|---|---|---|")
    for (name, prog), v in runs.items():
        emb = runs[(name, "embree-allhit")]
        ratio = statistics.median(e["cpu_s"] / g["cpu_s"] for e, g in zip(emb, v))
        spr = v[0]["surfaces_per_ray"] if prog.startswith("embree") else v[0]["gtubes_surfaces_per_ray"]
        print(f"| {name} | {prog} | {spr:.2f} | {statistics.median(x['cpu_s'] for x in v):.3f} | "
              f"{statistics.median(x['mrays_cpu'] for x in v):.2f} | {ratio:.2f}x |")


if __name__ == "__main__":
    main()
