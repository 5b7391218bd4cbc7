#!/usr/bin/env python3
"""Session 11 (issue #16, compact K-packet walk and leaf chains): the before/after rounds of
docs/benchmarks.md. Rows (JSON lines) to stdout.

Usage: 2026-12-21-compact12-ab.py ROUNDS BIN_F32 name=BIN ... -- SCENE_SPEC ...
  SCENE_SPEC: name:view:frames:f32_file:compact_file (compact_file may be {bin} to use
  name_compact_{bin}, or a plain path for every binary).
The f32 run uses BIN_F32; each name=BIN runs the compact file; all alternated in each round:
  gtubes bench FILE --layout f32|compact --size 1024x1024 --threads 2 --json --frames N [near]
Near cameras: neuron --camera-pos 0,0.3,6 --camera-target 0,0.3,0 --fovy 40; stream-var
--camera-pos 0,0,1.6 --camera-target 0,0,0 --fovy 40.
"""
import json
import os
import subprocess
import sys

NEAR = {
    "neuron": ["--camera-pos", "0,0.3,6", "--camera-target", "0,0.3,0", "--fovy", "40"],
    "stream-var": ["--camera-pos", "0,0,1.6", "--camera-target", "0,0,0", "--fovy", "40"],
}


def bench(binary, path, layout, frames, view, scene):
    cmd = [binary, "bench", path, "--size", "1024x1024", "--threads", "2", "--json",
           "--frames", str(frames)]
    if not path.endswith(".gtscene"):
        cmd += ["--layout", layout]
    if view == "near":
        cmd += NEAR[scene.split("_")[0]]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def main():
    args = sys.argv[1:]
    rounds, f32_bin = int(args[0]), args[1]
    i = args.index("--")
    bins = [a.split("=", 1) for a in args[2:i]]
    specs = [s.split(":") for s in args[i + 1:]]
    for r in range(1, rounds + 1):
        for scene, view, frames, f32_file, c_file in specs:
            runs = [("f32", f32_bin, f32_file, "f32")]
            runs += [(n, b, c_file.replace("{bin}", n), "compact") for n, b in bins]
            for name, binary, path, layout in runs:
                load = os.getloadavg()[0]
                d = bench(binary, path, layout, int(frames), view, scene)
                row = {"round": r, "scene": scene, "view": view, "run": name, "load": load,
                       "cpu_s": d["cpu_s"], "frame_s": d["frame_s"],
                       "bytes_per_link": d["bytes_per_link"], "hits": d["hits"],
                       "near": d.get("compact_near_predecessors"),
                       "explicit": d.get("compact_explicit_predecessors")}
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
