#!/usr/bin/env python3
"""The stress test of issue #16: a neuron assembly of N links generated, built and rendered.

    python3 benchsuite/billion.py [--links 1e9] [--layout compact|f32] [--dir /tmp/billion]
                                  [--frames 3] [--keep]

1. `gtubes assemble BASE --count C -o DIR/assembly.gtubes` (streamed to the file; C copies of the
   base neuron, C = links / base links, rounded up);
2. `gtubes build DIR/assembly.gtubes -o DIR/assembly.gtscene --layout compact` (the compact
   exact layout, ~15 B per link, by default; `--layout f32` for the exact input; bucketed above
   8M links, `--bucket-links` forces it);
3. `gtubes bench DIR/assembly.gtscene` at 2400x600 and 1024x1024 with the ray caster and scivis.

A disk-space check comes first (the .gtubes, the scene and the build's spill: ~42 B per link
compact, ~62 B f32; at 1e9 compact ~44 GB with the margin). Each step's wall time, CPU seconds and peak RSS
come from the kernel (wait4), its peak anonymous and file-backed RSS from /proc/PID/status
sampled every 50 ms (the build maps its .gtubes input: the pages it has read are file-backed,
reclaimable, and dropped from the process as the build goes). `--no-bench` stops after the
build. Prints one
JSON object (also appended to benchsuite/runs/billion-<date>.jsonl) and a Markdown row:
links, disk size of both files, assemble and build wall / CPU / peak RSS, load time, and per
frame CPU seconds and Mrays per CPU second, the layout's bytes per link and grid step. The
.gtubes is deleted once built, the scene at the end unless --keep (20 B per link, and ~15 B
(compact) or ~34 B (f32) per link: the f32 scene of a billion links does not fit this
machine's 24 GiB, the compact layout is for that).
"""
# Expected at 1e9 links (compact), extrapolated linearly from the 1e8 run (docs/scene-format.md,
# "The bucketed build": assemble 14 s / 98 MB; build 148 CPU s, 1.63 GB peak RSS, 1.33 GB
# anonymous, on this 2-core machine shared with three builds):
#   disk      ~42 GB at the build's peak (.gtubes 24 GB, scene 14.1 GB, spill 4 GB);
#   assemble  ~140 s, under 100 MB RSS (streamed);
#   build     ~1500 CPU s (~13 min of 2 free cores) plus the reads of the input: about ten
#             passes over the 24 GB .gtubes (checks, description, scan, histogram, sort, the
#             buckets' gathers, the encode) that no longer fit the page cache beside the
#             build, so at the disk's speed (~4 min at 1 GB/s, ~20 min at 200 MB/s);
#   memory    anonymous ~9 GB (4 B per point for the slots, ~4 B per link of topologies, one
#             bucket's build), file-backed at most one piece or bucket of the input;
#   bench     the 14 GB compact scene mapped, read lazily.
import argparse, json, math, os, platform, shutil, subprocess, sys, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GT = os.environ.get("GTUBES", os.path.join(os.environ.get("CARGO_TARGET_DIR", ROOT + "/target"), "release/gtubes"))
BASE = "/work/shared/data/swc/snudda_fs_DR-rat-Mar-13-08-1-536-R-cor-rep.swc"


def status_kb(pid, key):
    """A field of /proc/PID/status in kB (RssAnon, RssFile, VmHWM), or None once it has ended."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def timed(cmd):
    """Runs cmd: (stdout, wall s, CPU s, peak RSS bytes, peak anonymous RSS bytes, peak
    file-backed RSS bytes). CPU and peak RSS from the kernel's rusage of the child (wait4);
    the anonymous and file-backed peaks from /proc/PID/status (RssAnon, RssFile) sampled every
    50 ms: the resident pages of a read-only map of the input are RssFile, reclaimable page
    cache that VmHWM counts all the same."""
    t0 = time.time()
    out_f, err_f = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    p = subprocess.Popen(cmd, stdout=out_f, stderr=err_f)
    anon = filerss = 0
    while True:
        done, status, ru = os.wait4(p.pid, os.WNOHANG)
        if done:
            break
        a, f = status_kb(p.pid, "RssAnon"), status_kb(p.pid, "RssFile")
        anon, filerss = max(anon, a or 0), max(filerss, f or 0)
        time.sleep(0.05)
    wall = time.time() - t0
    out_f.seek(0), err_f.seek(0)
    stdout, stderr = out_f.read().decode(), err_f.read().decode()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.exit(f"failed ({code}): {' '.join(cmd)}\n{stderr[-3000:]}")
    cpu = ru.ru_utime + ru.ru_stime
    return stdout, wall, cpu, ru.ru_maxrss * 1024, anon * 1024, filerss * 1024


def disk_needed(links, layout):
    """Bytes the run needs on its disk at its peak (the build): the .gtubes (24 B per point:
    spheres, parents and SWC types; points ~ links), the scene (compact ~14.1 B per link, f32
    ~34) and the spill (4 B per point), with 5% to spare: ~44 GB for 1e9 links compact."""
    scene = 14.1 if layout == "compact" else 34
    return int(links * (24 + scene + 4) * 1.05)


def base_links(base):
    out = subprocess.run([GT, "info", base, "--json"], capture_output=True, text=True, check=True).stdout
    return json.loads(out)["links"]


def machine():
    """The machine, for the row (benchsuite/paper.py labels Fig. 10's large points with it)."""
    model = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
        mem = next(int(l.split()[1]) for l in open("/proc/meminfo") if l.startswith("MemTotal:"))
    except (OSError, StopIteration, ValueError):
        mem = 0
    return f"{model}, {os.cpu_count()} cores, {mem / 2**20:.0f} GiB"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--links", type=float, default=1e9, help="links to generate (default 1e9)")
    ap.add_argument("--base", default=BASE, help="base neuron (SWC)")
    ap.add_argument("--dir", default="/tmp/billion")
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--bucket-links", type=int, help="force the bucketed build with this bucket size")
    ap.add_argument("--layout", default="compact", choices=["compact", "f32"],
                    help="layout of the scene built (default compact)")
    ap.add_argument("--keep", action="store_true", help="keep the generated files")
    ap.add_argument("--no-bench", action="store_true", help="assemble and build only (no frames)")
    a = ap.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    need, free = disk_needed(a.links, a.layout), shutil.disk_usage(a.dir).free
    if need > free:
        sys.exit(f"{a.dir}: {a.links:.3g} links need ~{need / 1e9:.1f} GB of disk at the build "
                 f"(.gtubes 20 B + {a.layout} scene + spill 4 B per link), {free / 1e9:.1f} GB free")
    print(f"disk: ~{need / 1e9:.1f} GB needed, {free / 1e9:.1f} GB free in {a.dir}", file=sys.stderr)
    tubes, scene = os.path.join(a.dir, "assembly.gtubes"), os.path.join(a.dir, "assembly.gtscene")
    per = base_links(a.base)
    count = max(1, math.ceil(a.links / per))
    r = {"links_asked": a.links, "base": os.path.basename(a.base), "base_links": per, "copies": count,
         "layout": a.layout, "machine": machine()}
    try:
        _, r["assemble_s"], r["assemble_cpu_s"], r["assemble_rss"], r["assemble_anon"], _ = timed(
            [GT, "assemble", a.base, "--count", str(count), "--seed", "1", "-o", tubes])
        r["gtubes_bytes"] = os.path.getsize(tubes)
        print(f"assemble: {r['assemble_s']:.1f} s, {r['assemble_cpu_s']:.1f} CPU s, "
              f"peak RSS {r['assemble_rss'] / 1e9:.2f} GB (anonymous {r['assemble_anon'] / 1e9:.2f} GB)",
              file=sys.stderr, flush=True)
        build = [GT, "build", tubes, "-o", scene, "--threads", str(a.threads), "--layout", a.layout]
        if a.bucket_links:
            build += ["--bucket-links", str(a.bucket_links)]
        _, r["build_s"], r["build_cpu_s"], r["build_rss"], r["build_anon"], r["build_file_rss"] = timed(build)
        r["gtscene_bytes"] = os.path.getsize(scene)
        print(f"build: {r['build_s']:.1f} s, {r['build_cpu_s']:.1f} CPU s, "
              f"peak RSS {r['build_rss'] / 1e9:.2f} GB (anonymous {r['build_anon'] / 1e9:.2f} GB, "
              f"file-backed {r['build_file_rss'] / 1e9:.2f} GB)", file=sys.stderr, flush=True)
        os.remove(tubes)  # disk: the bench reads the scene only
        for size in ([] if a.no_bench else ["2400x600", "1024x1024"]):
            for renderer in ["raycast", "scivis"]:
                out, wall, cpu, rss, anon, _ = timed([GT, "bench", scene, "--size", size, "--renderer", renderer,
                                             "--frames", str(a.frames),
                                             "--threads", str(a.threads), "--json"])
                v = json.loads([l for l in out.splitlines() if l.startswith("{")][-1])
                key = f"{renderer}_{size}"
                r[key] = {"cpu_s_per_frame": v["cpu_s"], "frame_s": v["frame_s"],
                          "mrays_per_cpu_s": v["mrays_cpu"], "load_s": v["load_s"],
                          "peak_rss": rss, "peak_anon": anon, "hits": v["hits"]}
                r.setdefault("links", v["links"])
                r.setdefault("bytes_per_link", v["bytes_per_link"])
                r.setdefault("snap_step", v.get("snap_step"))
                r.setdefault("snap_max_displacement", v.get("snap_max_displacement"))
                r["load_s"] = min(r.get("load_s", 1e9), v["load_s"])
                print(f"{key}: {v['cpu_s']:.3f} CPU s/frame, {v['mrays_cpu']:.2f} Mrays/CPU s, "
                      f"load {v['load_s']:.2f} s", file=sys.stderr, flush=True)
    finally:
        if not a.keep:
            for f in (tubes, scene):
                if os.path.exists(f):
                    os.remove(f)
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    with open(os.path.join(ROOT, "benchsuite", "runs", time.strftime("billion-%Y-%m-%d.jsonl")), "a") as log:
        log.write(json.dumps(r) + "\n")
    print(json.dumps(r, indent=1))
    if a.no_bench:
        return
    gb = lambda b: f"{b / 1e9:.2f} GB"
    cell = lambda k: f"{r[k]['cpu_s_per_frame']:.2f} s / {r[k]['mrays_per_cpu_s']:.2f}"
    print("\n| links | layout | B/link | .gtubes | .gtscene | assemble wall / CPU / RSS | "
          "build wall / CPU / RSS (anon) | load | raycast 2400×600 | scivis 2400×600 | raycast 1024² | "
          "scivis 1024² |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {r['links']:,} | {a.layout} | {r['bytes_per_link']:.2f} | {gb(r['gtubes_bytes'])} | "
          f"{gb(r['gtscene_bytes'])} | "
          f"{r['assemble_s']:.0f} s / {r['assemble_cpu_s']:.0f} s / {gb(r['assemble_rss'])} | "
          f"{r['build_s']:.0f} s / {r['build_cpu_s']:.0f} s / {gb(r['build_rss'])} ({gb(r['build_anon'])}) | "
          f"{r['load_s']:.2f} s | "
          f"{cell('raycast_2400x600')} | {cell('scivis_2400x600')} | {cell('raycast_1024x1024')} | "
          f"{cell('scivis_1024x1024')} |")
    print("(frame cells: CPU s per frame / Mrays per CPU s)")


if __name__ == "__main__":
    main()
