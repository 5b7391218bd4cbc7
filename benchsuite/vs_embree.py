#!/usr/bin/env python3
"""gtubes vs Embree 3 round linear curves, side by side on the same scenes, camera, image size
and thread count, alternating the two programs, reporting medians and medians of ratios.

    python3 benchsuite/vs_embree.py [--links 1000000] [--rounds 5] [--threads 2] [--size 1024]
        [--views fitted,near] [--packets 1,8,16] [--scene neuron=/tmp/scenes/neuron_1m.tubes]
        [--before /tmp/gtubes_before]

Every round runs gtubes, each Embree mode (`--packet 1|8|16`: rtcIntersect1 and Embree's ray
packets) and, with `--before`, a second gtubes binary, in an order rotated each round; the ratio
to "Embree's best" is, per round, Embree's fastest mode in that round (least CPU per frame)
against gtubes. Views: `fitted` (both programs' default fit, from +z) and `near` (the near
cameras of issue #15: neuron eye 0,0.3,6 target 0,0.3,0; stream-var eye 0,0,1.6 target 0,0,0;
fovy 40).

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
# The main checkout sits beside shared/; a worktree one level deeper.
PEERS = next((p for p in (os.path.join(ROOT, "..", "shared", "peers"),
                          os.path.join(ROOT, "..", "..", "shared", "peers"))
              if os.path.isdir(p)), os.path.join(ROOT, "..", "shared", "peers"))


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


NEAR = {"neuron": ("0,0.3,6", "0,0.3,0"), "stream-var": ("0,0,1.6", "0,0,0")}


def run_embree(exe, path, a, kind, view, packet):
    cam = []
    if view == "near":
        eye, target = NEAR[kind]
        cam = ["--eye", eye, "--target", target, "--fov", "40"]
    out = sh([exe, path, "-w", str(a.size), "-H", str(a.size), "--frames", str(a.frames),
              "--threads", str(a.threads), "--packet", str(packet),
              "--out", "/tmp/gtubes-embree-out"] + cam)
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


def run_gtubes(exe, path, a, kind, view):
    cam = []
    if view == "near":
        eye, target = NEAR[kind]
        cam = ["--camera-pos", eye, "--camera-target", target, "--fovy", "40"]
    out = sh([exe, "bench", path, "--size", f"{a.size}x{a.size}", "--frames", str(a.frames),
              "--threads", str(a.threads), "--json"] + cam)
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
    p.add_argument("--views", default="fitted,near")
    p.add_argument("--packets", default="1,8,16", help="Embree modes (--packet N)")
    p.add_argument("--scene", action="append", default=[],
                   help="KIND=FILE: use this scene file instead of generating one")
    p.add_argument("--gtubes", default=os.path.join(ROOT, "target", "release", "gtubes"))
    p.add_argument("--before", help="a second gtubes binary, alternated as 'before'")
    a = p.parse_args()
    gt = a.gtubes
    if not os.path.exists(gt):
        sys.exit(f"{gt} missing: run `cargo build --release` first")
    emb = embree_bin()
    given = dict(s.split("=", 1) for s in a.scene)
    packets = [int(x) for x in a.packets.split(",")]
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    log = os.path.join(ROOT, "benchsuite", "runs",
                       f"{datetime.date.today()}-{socket.gethostname()}.jsonl")
    print(f"{a.size}x{a.size}, {a.threads} threads, {a.frames} frames, {a.rounds} rounds")
    summary = []
    for kind in a.kinds.split(","):
        path = given.get(kind) or scene(kind, a.links)
        for view in a.views.split(","):
            progs = [("gtubes", lambda: run_gtubes(gt, path, a, kind, view))]
            if a.before:
                progs.append(("before", lambda: run_gtubes(a.before, path, a, kind, view)))
            for pk in packets:
                progs.append((f"embree{pk}", lambda pk=pk: run_embree(emb, path, a, kind, view, pk)))
            rows = {name: [] for name, _ in progs}
            for r in range(a.rounds):
                k = r % len(progs)
                for name, fn in progs[k:] + progs[:k]:
                    res = fn()
                    rows[name].append(res)
                    with open(log, "a") as f:
                        f.write(json.dumps({"scene": kind, "links": a.links, "view": view,
                                            "program": name, "load": os.getloadavg()[0],
                                            **res}) + "\n")
            embs = [n for n in rows if n.startswith("embree")]
            best = [min(rows[n][r]["cpu_s"] for n in embs) for r in range(a.rounds)]
            def med(name, k):
                return statistics.median(x[k] for x in rows[name])
            def vs_best(name):
                return statistics.median(b / x["cpu_s"] for b, x in zip(best, rows[name]))
            print(f"\n{kind} {a.links} links, {view} view   (hits: " +
                  ", ".join(f"{n} {rows[n][0]['hits']}" for n in rows) + ")")
            print(f"{'':10}{'build_s':>10}{'frame_s':>10}{'cpu_s':>10}{'Mrays_cpu':>11}{'B/link':>9}"
                  f"{'best_embree_cpu/this':>22}")
            for name in rows:
                print(f"{name:10}{med(name,'build_s'):10.3f}{med(name,'frame_s'):10.4f}"
                      f"{med(name,'cpu_s'):10.4f}{med(name,'mrays_cpu'):11.3f}"
                      f"{med(name,'bytes_per_link'):9.1f}{vs_best(name):21.2f}x")
            summary.append((kind, view, {n: vs_best(n) for n in rows if not n.startswith("embree")},
                            min(embs, key=lambda n: med(n, "cpu_s"))))
    print("\nthroughput (CPU) vs Embree's best mode, medians of per-round ratios:")
    for kind, view, r, fastest in summary:
        print(f"  {kind:11} {view:7} " + "  ".join(f"{n} {v:.2f}x" for n, v in r.items()) +
              f"   (fastest Embree mode: {fastest})")


if __name__ == "__main__":
    main()
