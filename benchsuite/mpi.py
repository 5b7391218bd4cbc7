#!/usr/bin/env python3
"""Strong (and, with --weak, weak) scaling of gtubes under MPI on loopback ranks of this
machine: the same scene, camera and image on 1, 2 and 3 ranks, image-parallel and data-parallel (composited by direct send or
by a gather at rank 0), opaque and transparent, through `gtubes bench` as an MPI job
(`mpirun -n P gtubes bench ... --mpi-mode image|data --mpi-composite direct|gather --json`).

    python3 benchsuite/mpi.py [--links 1000000] [--ranks 1,2,3] [--rounds 3] [--size 1024]
                              [--threads 1] [--modes image,data,data-gather] [--opacities 1,0.3]
                              [--scene PATH] [--weak LINKS [--gtscene]] [--renderer R]

`--scene` takes a tube file or a prebuilt `.gtscene` of either layout (`gtubes build X.tubes
-o X.gtscene [--layout compact]`) instead of the generated neuron; with a `.gtscene` each
data-mode rank reads only its part of the file (a one-rank job maps it whole), and so it does
with a `.gtubes` that has a brick index (format 1.1: `gtubes convert X.tubes X.gtubes` writes
it); each image-mode rank maps or loads the whole file, and the memory table compares each
rank's peak RSS and the file's pages it read with 1/P of the one-rank run.

`--weak LINKS`: weak scaling instead, the neuron of `gen.py` with LINKS * P / max(P) links at P
ranks (so the largest run has LINKS), generated once under /tmp/gtubes-scenes; with
`--gtscene` each is built once into a `.gtscene` (f32 layout) and rendered from that, so a
data-mode rank reads only its part. The work per rank stays the same; ideally so do the frame
time and each rank's memory.

Needs a release build with the feature `mpi` (`cargo build --release --features mpi`; the binary
is looked up under $CARGO_TARGET_DIR, else target/), `mpirun` (Open MPI), and numpy for
../shared/peers/gen.py unless the scene exists. Per run it reports the frame time at rank 0
(barrier to whole image), CPU seconds per frame summed over the ranks and per rank, each rank's
own render time, the compositing time at rank 0 (image: the gather of the bands; data: the
exchange of fragments, the blend and the gather of finished pixels), the bytes sent per frame
(all ranks), and per rank the links kept, the scene's bytes (geometry + BVH + attributes) and the peak
RSS. The compositing time and the bytes do not depend on how many cores the ranks share; the
frame times on a 2-core machine do (ranks beyond the cores are oversubscribed, and the machine
is shared): there, read CPU seconds, not wall time. Modes and rank counts alternate within each
round; medians over rounds. Appends one JSON line per run to
benchsuite/runs/<date>-<host>-mpi.jsonl.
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
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_mpi_yield_when_idle="1")


def scene(links):
    if links == 1_000_000 and os.path.exists("/tmp/scenes/neuron_1m.tubes"):
        return "/tmp/scenes/neuron_1m.tubes"
    path = f"/tmp/gtubes-scenes/neuron_{links}.tubes"
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        subprocess.run([sys.executable, os.path.join(PEERS, "gen.py"), "neuron", "--links",
                        str(links), "-o", path], check=True)
    return path


def prebuilt(exe, tubes):
    """`tubes` built once into a .gtscene beside it (f32 layout)."""
    path = tubes.rsplit(".", 1)[0] + ".gtscene"
    if not os.path.exists(path):
        subprocess.run([exe, "build", tubes, "-o", path], check=True)
    return path


def run(exe, path, ranks, mode, opacity, a):
    mpi_mode, _, composite = mode.partition("-")
    cmd = ["mpirun", "-n", str(ranks), "--oversubscribe", "--bind-to", "none", exe, "bench", path,
           "--size", f"{a.size}x{a.size}", "--frames", str(a.frames), "--threads",
           str(a.threads), "--mpi-mode", mpi_mode, "--mpi-composite", composite or "direct",
           "--opacity", str(opacity), "--renderer", a.renderer, "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=ENV).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--links", type=int, default=1_000_000)
    p.add_argument("--ranks", default="1,2,3")
    p.add_argument("--modes", default="image,data,data-gather",
                   help="image, data (direct send), data-gather")
    p.add_argument("--opacities", default="1,0.3", help="--opacity of each run")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--threads", type=int, default=1, help="worker threads per rank")
    p.add_argument("--scene", help="a tube file or .gtscene to render instead of the neuron")
    p.add_argument("--weak", type=int, metavar="LINKS",
                   help="weak scaling: LINKS * P / max(P) links at P ranks")
    p.add_argument("--gtscene", action="store_true",
                   help="with --weak: render each neuron from a .gtscene built once")
    p.add_argument("--renderer", default="raycast", help="--renderer of each run")
    a = p.parse_args()
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    exe = os.path.join(target, "release", "gtubes")
    ranks = [int(r) for r in a.ranks.split(",")]
    if a.weak:
        paths = {n: scene(round(a.weak * n / max(ranks))) for n in ranks}
        if a.gtscene:
            paths = {n: prebuilt(exe, t) for n, t in paths.items()}
    else:
        paths = {n: a.scene or scene(a.links) for n in ranks}
    path = paths[max(ranks)]
    modes = a.modes.split(",")
    opacities = [float(o) for o in a.opacities.split(",")]
    runs = {}
    rows = {}
    for _ in range(a.rounds):
        for o in opacities:
            for n in ranks:
                for m in modes:
                    runs.setdefault((o, m, n), []).append(run(exe, paths[n], n, m, o, a))
    stamp = datetime.datetime.now(datetime.timezone.utc)
    log = os.path.join(ROOT, "benchsuite", "runs",
                       f"{stamp:%Y-%m-%d}-{socket.gethostname()}-mpi.jsonl")
    os.makedirs(os.path.dirname(log), exist_ok=True)
    med = statistics.median
    mib = 1 / (1 << 20)
    scaling = f"weak, {a.weak} links at P = {max(ranks)}" if a.weak else "strong"
    print(f"{path}: {scaling}, {a.renderer}, {a.size}x{a.size}, {a.threads} thread(s) per rank, "
          f"{a.rounds} rounds x {a.frames} frames, medians")
    print(f"{'opac':4} {'mode':11} {'P':>2} {'frame_s':>8} {'cpu_s':>8} {'render_s/rank':>24} "
          f"{'composite_s':>11} {'MB_sent':>8} {'links/rank':>24} {'scene_MiB/rank':>20} "
          f"{'rss_MiB/rank':>20}")
    with open(log, "a") as f:
        for (o, m, n), rs in runs.items():
            per = lambda k: [med(r[k][i] for r in rs) for i in range(n)]
            row = {
                "mode": m, "opacity": o, "ranks": n, "input": paths[n], "size": a.size,
                "threads": a.threads, "renderer": a.renderer,
                "scaling": "weak" if a.weak else "strong",
                "frame_s": med(r["frame_s"] for r in rs), "cpu_s": med(r["cpu_s"] for r in rs),
                "composite_s": med(r["composite_s"] for r in rs),
                "bytes_sent_per_frame": med(r["bytes_sent_per_frame"] for r in rs),
                "render_s_per_rank": per("render_s_per_rank"),
                "cpu_s_per_rank": per("cpu_s_per_rank"),
                "links_per_rank": per("links_per_rank"),
                "scene_bytes_per_rank": per("scene_bytes_per_rank"),
                "peak_rss_bytes_per_rank": per("peak_rss_bytes_per_rank"),
                "touched_bytes_per_rank": (per("touched_bytes_per_rank")
                                           if "touched_bytes_per_rank" in rs[0] else None),
                "file_bytes": rs[0].get("file_bytes"),
                "links": rs[0]["links"], "hits": rs[0]["hits"], "time": stamp.isoformat(),
                "host": socket.gethostname(), "mpi_library": rs[0]["mpi_library"].split(",")[0],
            }
            f.write(json.dumps(row) + "\n")
            fmt = lambda v, s=1.0, d=3: " ".join(f"{x * s:.{d}f}" for x in v)
            print(f"{o:4.2f} {m:11} {n:>2} {row['frame_s']:8.4f} {row['cpu_s']:8.4f} "
                  f"{fmt(row['render_s_per_rank']):>24} {row['composite_s']:11.4f} "
                  f"{row['bytes_sent_per_frame'] / 1e6:8.2f} "
                  f"{fmt(row['links_per_rank'], 1, 0):>24} "
                  f"{fmt(row['scene_bytes_per_rank'], mib, 1):>20} "
                  f"{fmt(row['peak_rss_bytes_per_rank'], mib, 1):>20}")
            rows[(o, m, n)] = row
    if not a.weak:
        memory_table(rows, mib)
    print(f"appended to {log}")


def memory_table(rows, mib):
    """Data mode: each rank's peak RSS (and, from a .gtscene, the file's pages it read) against
    1/P of the one-rank run's."""
    one = {(o, m): r for (o, m, n), r in rows.items() if n == 1 and m.startswith("data")}
    if not one:
        return
    print("memory per rank in data mode against 1/P of one rank's (peak RSS; pages of the file "
          "read)")
    print(f"{'opac':4} {'mode':11} {'P':>2} {'rss_MiB/rank':>22} {'rss/(rss1/P)':>18} "
          f"{'read_MiB/rank':>22} {'read/file':>16}")
    for (o, m, n), r in sorted(rows.items()):
        base = one.get((o, m))
        if base is None or not m.startswith("data"):
            continue
        rss1 = base["peak_rss_bytes_per_rank"][0]
        rss = r["peak_rss_bytes_per_rank"]
        ratio = " ".join(f"{x / (rss1 / n):.2f}" for x in rss)
        touched = r.get("touched_bytes_per_rank") or []
        fb = r.get("file_bytes") or 0
        read = " ".join(f"{x * mib:.1f}" for x in touched) or "-"
        frac = " ".join(f"{x / fb:.2f}" for x in touched) if fb else "-"
        print(f"{o:4.2f} {m:11} {n:>2} {' '.join(f'{x * mib:.1f}' for x in rss):>22} "
              f"{ratio:>18} {read:>22} {frac:>16}")


if __name__ == "__main__":
    main()
