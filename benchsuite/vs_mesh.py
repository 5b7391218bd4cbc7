#!/usr/bin/env python3
"""Table 3: tubes against their tessellation, alternated in the same session.

    python3 benchsuite/vs_mesh.py [--rounds 2] [--frames 3] [--vtk]

For each (scene, quality) pair runs `gtubes bench` (tubes) and `gtubes bench --mesh` (the
triangles, same BVH, ray caster and camera) one after the other, ROUNDS times, and prints the
medians. With --vtk also runs ../shared/peers/vtk_bench.py (vtkTubeFilter + offscreen OpenGL)
on the 12-side cases. Raw runs go to benchsuite/runs/mesh-<date>.jsonl.
"""
import argparse, json, os, statistics, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GT = os.environ.get("GTUBES", os.path.join(os.environ.get("CARGO_TARGET_DIR", ROOT + "/target"), "release/gtubes"))
VTK = os.path.join(ROOT, "..", "shared", "peers", "vtk_bench.py")
CASES = [  # (scene, quality); paper quality at 100k links: 1M would be ~1.1G triangles
    ("/tmp/scenes/neuron_1m.tubes", "vtk12"),
    ("/tmp/scenes/streamvar_1m.tubes", "vtk12"),
    ("/tmp/scenes/neuron_100k.tubes", "paper"),
    ("/tmp/scenes/streamvar_100k.tubes", "paper"),
]


def run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    line = [l for l in out.splitlines() if l.startswith("{") or l.startswith("JSON ")][-1]
    return json.loads(line.removeprefix("JSON "))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--size", default="1024x1024")
    ap.add_argument("--vtk", action="store_true")
    ap.add_argument("--only", help="substring of the scene path")
    a = ap.parse_args()
    os.makedirs(os.path.join(ROOT, "benchsuite", "runs"), exist_ok=True)
    log = open(os.path.join(ROOT, "benchsuite", "runs", time.strftime("mesh-%Y-%m-%d.jsonl")), "a")
    w, h = a.size.split("x")
    common = ["--size", a.size, "--frames", str(a.frames), "--threads", "2", "--json"]
    res = {}
    for r in range(a.rounds):
        for scene, q in CASES:
            if a.only and a.only not in scene:
                continue
            runs = [("tubes", [GT, "bench", scene] + common),
                    ("mesh", [GT, "bench", scene, "--mesh", "--quality", q] + common)]
            if a.vtk and q == "vtk12":
                runs.append(("vtk", [sys.executable, VTK, scene, "-w", w, "-H", h, "--sides", "12",
                                     "--frames", str(a.frames)]))
            for kind, cmd in runs:
                v = run(cmd)
                v.update(round=r, kind=kind, scene=scene, quality=q)
                log.write(json.dumps(v) + "\n"); log.flush()
                res.setdefault((scene, q, kind), []).append(v)
                print(f"round {r} {os.path.basename(scene)} {q} {kind}: "
                      f"frame {v.get('frame_s'):.4f} s build {v.get('build_s', v.get('tessellate_s'))}",
                      file=sys.stderr)
    med = lambda vs, k: statistics.median(v[k] for v in vs) if all(k in v and v[k] is not None for v in vs) else None
    print("| scene | program | triangles | bytes/link | build_s | frame_s (wall) | cpu_s/frame | Mrays/s (wall) | Mrays_cpu |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (scene, q, kind), vs in res.items():
        name = os.path.basename(scene).removesuffix(".tubes")
        if kind == "vtk":
            tri = med(vs, "triangles"); bpl = med(vs, "polydata_kib") * 1024 / vs[0]["links"]
            fs = med(vs, "frame_s"); n = int(w) * int(h)
            print(f"| {name} | VTK tube filter 12 sides (OpenGL llvmpipe) | {tri:,.0f} | {bpl:.0f} (polydata) "
                  f"| {med(vs, 'tessellate_s'):.2f} (tessellate) | {fs:.3f} | {med(vs, 'cpu_s'):.3f} | {n / fs * 1e-6:.2f} | |")
            continue
        tri = med(vs, "triangles") if kind == "mesh" else 0
        label = "tubes (exact)" if kind == "tubes" else f"mesh {q}"
        build = med(vs, "build_s") + (med(vs, "tessellate_s") if kind == "mesh" else 0)
        print(f"| {name} | {label} | {tri:,.0f} | {med(vs, 'bytes_per_link'):.1f} | {build:.2f} "
              f"| {med(vs, 'frame_s'):.4f} | {med(vs, 'cpu_s'):.4f} | {med(vs, 'mrays_per_s'):.2f} | {med(vs, 'mrays_cpu'):.2f} |")


if __name__ == "__main__":
    main()
