#!/usr/bin/env python3
"""The paper's Table 1 on gtubes: the implementation variants of crates/variants (separate vs
combined primitives, cone data on the fly vs precomputed) on the same scenes, camera, image
size and thread count, alternating the variants within each round, reporting medians and
medians of per-round ratios to the shipped variant.

    python3 benchsuite/variants.py [--links 1000000] [--rounds 5] [--threads 2] [--size 1024]

Needs numpy (for ../shared/peers/gen.py, unless the scenes exist) and a release build of gtubes
(`cargo build --release`; the binary is looked up under $CARGO_TARGET_DIR, else target/). Every
variant, the shipped one included, is timed through the shipped renderers' tile loop
(`gtubes bench --variant V`; the variants implement `gtubes_scene::Traceable`), so ratios
compare primitive layouts and kernels, not frame loops; `gtubes bench` without --variant runs
beside them as `shipped-render` (the same loop over the same scene as `combined-onthefly`).
The machine is shared and noisy: CPU seconds per frame (getrusage) are reported beside wall
time and only ratios measured in the same round are compared. Appends one JSON line per run to
benchsuite/runs/<date>-<host>-variants.jsonl.
"""
import argparse
import datetime
import json
import os
import socket
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS = os.path.join(ROOT, "..", "shared", "peers")
VARIANTS = ["combined-onthefly", "combined-onthefly-scalar", "combined-precomputed",
            "separate-onthefly", "separate-precomputed"]
BASE = "combined-onthefly"


def sh(cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def scene(kind, links):
    # The peers' scenes, where the other benchmarks left them.
    short = {"neuron": "neuron", "stream-var": "streamvar"}[kind]
    if links == 1_000_000 and os.path.exists(f"/tmp/scenes/{short}_1m.tubes"):
        return f"/tmp/scenes/{short}_1m.tubes"
    path = f"/tmp/gtubes-scenes/{kind}_{links}.tubes"
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        sh([sys.executable, os.path.join(PEERS, "gen.py"), kind, "--links", str(links), "-o", path])
    return path


def run(exe, path, variant, a):
    cmd = [exe, "bench", path, "--size", f"{a.size}x{a.size}", "--frames", str(a.frames),
           "--threads", str(a.threads), "--json"]
    if variant != "shipped-render":
        cmd += ["--variant", variant]
    d = json.loads(sh(cmd))
    return {"build_s": d["build_s"], "build_cpu_s": d["build_cpu_s"], "frame_s": d["frame_s"],
            "cpu_s": d["cpu_s"], "fps": 1.0 / d["frame_s"], "fps_cpu": a.threads / d["cpu_s"],
            "mrays_cpu": d["mrays_cpu"], "hits": d["hits"], "bytes_per_link": d["bytes_per_link"],
            "geometry_bytes": d["geometry_bytes"], "bvh_bytes": d["bvh_bytes"],
            "primitives": d["bvh_primitives"]}


def table(kind, links, rows):
    """Markdown table: medians, and medians of per-round ratios to the shipped variant and to
    its scalar twin (the fair baseline for the scalar variants)."""
    def med(n, k):
        return statistics.median(x[k] for x in rows[n])

    def ratio(n, k, base=BASE):
        return statistics.median(x[k] / b[k] for x, b in zip(rows[n], rows[base]))

    print(f"\n{kind}, {links} links, {len(rows[BASE])} rounds")
    print("| variant | fps (CPU) | fps (wall) | fps (CPU) / shipped | fps (CPU) / scalar shipped "
          "| B/link | B/link / shipped | build_s | build / shipped | BVH primitives | hits |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in rows:
        print(f"| `{n}` | {med(n, 'fps_cpu'):.2f} | {med(n, 'fps'):.2f} | {ratio(n, 'fps_cpu'):.2f}x "
              f"| {ratio(n, 'fps_cpu', 'combined-onthefly-scalar'):.2f}x "
              f"| {med(n, 'bytes_per_link'):.1f} | {ratio(n, 'bytes_per_link'):.2f}x "
              f"| {med(n, 'build_s'):.3f} | {ratio(n, 'build_s'):.2f}x "
              f"| {rows[n][0]['primitives']:,} | {rows[n][0]['hits']:,} |")


def from_log(path):
    """Rebuilds the tables from a JSONL log (`--report`), without running anything."""
    by_scene = {}
    with open(path) as f:
        for line in f:
            d = json.loads(line)
            rows = by_scene.setdefault((d["scene"], d["links"]), {n: [] for n in VARIANTS + ["shipped-render"]})
            rows[d["variant"]].append(d)
    for (kind, links), rows in by_scene.items():
        for n in rows:
            rows[n].sort(key=lambda d: d["round"])
        table(kind, links, rows)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--links", type=int, default=1_000_000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--kinds", default="neuron,stream-var")
    p.add_argument("--report", metavar="LOG", help="print the tables of an earlier JSONL log")
    a = p.parse_args()
    if a.report:
        return from_log(a.report)
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    exe = os.path.join(target, "release", "gtubes")
    if not os.path.exists(exe):
        sys.exit(f"{exe} missing: run `cargo build --release` first")
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    log = os.path.join(ROOT, "benchsuite", "runs",
                       f"{datetime.date.today()}-{socket.gethostname()}-variants.jsonl")
    names = VARIANTS + ["shipped-render"]
    print(f"{a.size}x{a.size}, {a.threads} threads, {a.frames} frames, {a.rounds} rounds")
    for kind in a.kinds.split(","):
        path = scene(kind, a.links)
        rows = {n: [] for n in names}
        for r in range(a.rounds):
            # Rotate the order each round so no variant always runs first (or last).
            order = names[r % len(names):] + names[:r % len(names)]
            for n in order:
                res = run(exe, path, n, a)
                rows[n].append(res)
                with open(log, "a") as f:
                    f.write(json.dumps({"scene": kind, "links": a.links, "variant": n,
                                        "round": r, "size": a.size, "threads": a.threads, **res}) + "\n")

        table(kind, a.links, rows)


if __name__ == "__main__":
    main()
