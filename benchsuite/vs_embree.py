#!/usr/bin/env python3
"""gtubes vs Embree 3 round linear curves, side by side on the same scenes, camera, image size
and thread count, alternating the two programs, reporting medians and medians of ratios.

    python3 benchsuite/vs_embree.py [--links 1000000] [--rounds 5] [--threads 2] [--size 1024]

Needs: numpy (for ../shared/peers/gen.py), Debian's libembree-dev and a C compiler (the peer
harness is copied to /tmp and built there, since shared/ is read-only), and a release build of
gtubes (`cargo build --release`). The machines are shared and noisy: CPU seconds per frame
(getrusage) are reported beside wall time, and only ratios measured in the same round are
compared. Writes one JSON line per run to benchsuite/runs/<date>-<host>.jsonl.
"""
import argparse
import datetime
import json
import os
import shutil
import socket
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS = os.path.join(ROOT, "..", "shared", "peers")


def sh(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


def embree_bin():
    dst = "/tmp/gtubes-peers"
    exe = os.path.join(dst, "embree_bench")
    if not os.path.exists(exe):
        shutil.rmtree(dst, ignore_errors=True)
        shutil.copytree(PEERS, dst)
        for dirpath, _, files in os.walk(dst):
            os.chmod(dirpath, 0o755)
            for f in files:
                os.chmod(os.path.join(dirpath, f), 0o644)
        sh(["make", "-C", dst])
    return exe


def scene(kind, links):
    path = f"/tmp/gtubes-scenes/{kind}_{links}.tubes"
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        sh([sys.executable, os.path.join(PEERS, "gen.py"), kind, "--links", str(links), "-o", path])
    return path


def run_embree(exe, path, a):
    out = sh([exe, path, "-w", str(a.size), "-H", str(a.size), "--frames", str(a.frames),
              "--threads", str(a.threads), "--out", "/tmp/gtubes-embree-out"])
    line = next(l for l in out.splitlines() if l.startswith("JSON "))
    d = json.loads(line[5:])
    # Shared buffers beside Embree's own allocations: float4 vertices (chains duplicate branch
    # points), a u32 index and a flags byte per segment.
    geo = next(l for l in out.splitlines() if l.startswith("geometry "))
    nums = geo.split("(")[1].split()
    segments, vertices = int(nums[0]), int(nums[2])
    buffers = 16 * vertices + 5 * segments
    return {"build_s": d["build_s"], "frame_s": d["frame_s"], "cpu_s": d["cpu_s"],
            "mrays_cpu": d["mrays_cpu"], "hits": d["hits"],
            "bytes_per_link": (d["embree_bytes"] + buffers) / d["links"]}


def run_gtubes(exe, path, a):
    out = sh([exe, "bench", path, "--size", f"{a.size}x{a.size}", "--frames", str(a.frames),
              "--threads", str(a.threads), "--json"])
    d = json.loads(out)
    return {k: d[k] for k in ["build_s", "frame_s", "cpu_s", "mrays_cpu", "hits", "bytes_per_link"]}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--links", type=int, default=1_000_000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--kinds", default="neuron,stream-var")
    a = p.parse_args()
    gt = os.path.join(ROOT, "target", "release", "gtubes")
    if not os.path.exists(gt):
        sys.exit(f"{gt} missing: run `cargo build --release` first")
    emb = embree_bin()
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    log = os.path.join(ROOT, "benchsuite", "runs",
                       f"{datetime.date.today()}-{socket.gethostname()}.jsonl")
    print(f"{a.size}x{a.size}, {a.threads} threads, {a.frames} frames, {a.rounds} rounds")
    for kind in a.kinds.split(","):
        path = scene(kind, a.links)
        rows = {"gtubes": [], "embree": []}
        for r in range(a.rounds):
            order = [("gtubes", run_gtubes, gt), ("embree", run_embree, emb)]
            if r % 2:
                order.reverse()
            for name, fn, exe in order:
                res = fn(exe, path, a)
                rows[name].append(res)
                with open(log, "a") as f:
                    f.write(json.dumps({"scene": kind, "links": a.links, "program": name, **res}) + "\n")
        def med(name, k):
            return statistics.median(x[k] for x in rows[name])
        def ratio(k, inverse=False):
            v = [(e[k] / g[k]) if inverse else (g[k] / e[k]) for g, e in zip(rows["gtubes"], rows["embree"])]
            return statistics.median(v)
        print(f"\n{kind} {a.links} links   (hits gtubes {rows['gtubes'][0]['hits']}, embree {rows['embree'][0]['hits']})")
        print(f"{'':10}{'build_s':>10}{'frame_s':>10}{'cpu_s':>10}{'Mrays_cpu':>11}{'B/link':>9}")
        for name in rows:
            print(f"{name:10}{med(name,'build_s'):10.3f}{med(name,'frame_s'):10.4f}{med(name,'cpu_s'):10.4f}"
                  f"{med(name,'mrays_cpu'):11.3f}{med(name,'bytes_per_link'):9.1f}")
        print(f"median ratios gtubes/embree: Mrays_cpu {ratio('mrays_cpu'):.2f}x, "
              f"build time {ratio('build_s'):.2f}x, bytes/link {ratio('bytes_per_link'):.2f}x")


if __name__ == "__main__":
    main()
