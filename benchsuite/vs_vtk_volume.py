#!/usr/bin/env python3
"""gtubes against VTK on tubes + a volume + two slices: the same data, transfer function and
camera, both frame times and both images side by side (issue #14, "Speed and memory").

    PY=/path/to/venv-with-vtk/bin/python3      # VTK 9.x and numpy (the peers' requirements)
    python3 benchsuite/make_head_volume.py /tmp/head.nii.gz
    $PY benchsuite/vs_vtk_volume.py --gtubes target/release/gtubes \\
        --tracts /work/shared/data/vtk/wma_brain_0001.vtk --volume /tmp/head.nii.gz \\
        --out /tmp/vs_vtk [--size 1024] [--frames 5] [--threads 2]

What each side draws
--------------------
* Tubes: gtubes ray-traces the exact tube surfaces (radius --radius); VTK tessellates the same
  polylines with vtkTubeFilter (12 sides, capped, the peers' setting) and rasterises them with
  OpenGL offscreen (EGL / Mesa llvmpipe here: a CPU rasteriser). Shading differs on purpose:
  gtubes's scivis renderer (one directional light with shadows, sky AO, both passing through the
  volume), VTK's headlight Phong without shadows. The tube colour is gtubes's default
  (0.9, 0.8, 0.6): linear RGB for gtubes, display RGB for VTK.
* The volume: gtubes's emission-absorption march (renderers' `layers_medium`) and VTK's
  vtkFixedPointVolumeRayCastMapper (CPU ray casting, its own threads), both trilinear, unshaded,
  one sample per voxel (1 mm), both with the same colour and opacity transfer function:
  - Window: the volume values at x = 0 and x = 1 of the transfer function (gtubes
    --volume-range; both from the numbers this script computes: the 2nd and 98th percentiles,
    as gtubes's default).
  - Opacity: gtubes's `--volume-tf X:A,...` gives A, the opacity of a slab `--volume-unit`
    thick (1 mm), so gtubes's extinction is sigma(x) = -ln(1 - A(x)) / unit per mm and a step of
    length ds keeps exp(-sigma ds) = (1 - A)^(ds / unit). VTK's scalar opacity function gives,
    per scalar value, the opacity of a segment of length `ScalarOpacityUnitDistance` (world
    units), and its mappers correct each sample's opacity to 1 - (1 - A)^(ds / unit_distance):
    the same rule. So the script hands VTK the same (value, A) points with
    SetScalarOpacityUnitDistance(unit): exactly the same extinction per mm. (VTK interpolates the
    opacity points linearly in the value, as gtubes's baked table does in x.)
  - Colour: gtubes's `greys_r` map (black at x = 0, white at x = 1), which gtubes converts to
    linear RGB before it composites and back to sRGB on output; VTK's colour function gets the
    same map's end points as a linear ramp and composites the display values directly (VTK
    has no linear-light compositing), so mid-greys differ a little.
* Slices: gtubes's `--slice k=0.5 --slice i=0.5` (opaque, a grey ramp over the window, unlit);
  VTK: two vtkImageActor planes through the same voxel indices with the same window
  (vtkImageMapToWindowLevelColors, linear interpolation). gtubes samples the slice trilinearly at
  the exact plane; VTK draws the voxel plane as a texture.
* Camera: gtubes's own fit (`gtubes bench --print-camera`), handed to VTK as position, focal
  point, view-up and vertical view angle: the same pinhole (README "Camera").

What each draws wrong (the notes this script prints, seen on the images)
-----------------------------------------------------------------------
* VTK: the volume mapper composites against the opaque geometry's depth buffer only: tubes and
  slices are opaque here, so the order is right, but a translucent tube or slice would be drawn
  over or under the whole volume (no interleaving of translucent geometry and volume samples);
  gtubes marches between every pair of surfaces. VTK's tubes are 12-gon prisms (faceted
  silhouettes and highlights, joints with gaps or overlaps at bends); gtubes's are exact.
  The fixed-point mapper quantises opacity and colour to 15 bits and lowers the sample rate
  while interacting (turned off here: AutoAdjustSampleDistances off).
* gtubes: the march is a quadrature at one sample per voxel with a jittered offset: a single
  1-spp frame (what is timed) shows fine sampling noise in the volume that progressive frames
  average away; the saved gtubes image is --spp 16. Volume shadows on the tubes are marched at
  4 voxels per step (MediumOptions::coarse).

Outputs: OUT/gtubes.png, OUT/vtk.png, OUT/side_by_side.png (gtubes left, VTK right),
OUT/result.json (frame times, CPU seconds per frame, settings). Frame times: gtubes's are from
`gtubes bench --json` (median wall and CPU seconds per frame over --frames 1-spp frames); VTK's
are the median wall and process CPU seconds of --frames rw.Render() calls after a first one
(which uploads the geometry and builds the mapper's tables).
"""
import argparse
import gzip
import json
import os
import struct
import subprocess
import sys
import time

import numpy as np


def read_nifti_u8(path):
    """(data (nz, ny, nx) u8, origin, spacing) of an axis-aligned 8-bit NIfTI-1 (what
    make_head_volume.py writes); anything else is refused."""
    raw = gzip.open(path).read() if path.endswith(".gz") else open(path, "rb").read()
    if struct.unpack_from("<i", raw, 0)[0] != 348:
        sys.exit(f"{path}: not a little-endian NIfTI-1 file")
    dim = struct.unpack_from("<8h", raw, 40)
    datatype = struct.unpack_from("<h", raw, 70)[0]
    vox_offset = int(struct.unpack_from("<f", raw, 108)[0])
    slope, inter = struct.unpack_from("<ff", raw, 112)
    sform_code = struct.unpack_from("<h", raw, 254)[0]
    srow = [struct.unpack_from("<4f", raw, 280 + 16 * r) for r in range(3)]
    if dim[0] != 3 or datatype != 2 or sform_code <= 0:
        sys.exit(f"{path}: need a 3-D uint8 volume with an sform")
    if any(srow[r][c] != 0 for r in range(3) for c in range(3) if r != c) or min(
        srow[r][r] for r in range(3)
    ) <= 0:
        sys.exit(f"{path}: the sform is not axis-aligned with positive steps")
    if slope not in (0.0, 1.0) or inter != 0.0:
        sys.exit(f"{path}: scaled values are not supported here")
    nx, ny, nz = dim[1:4]
    data = np.frombuffer(raw, np.uint8, nx * ny * nz, vox_offset).reshape(nz, ny, nx)
    return data, [srow[r][3] for r in range(3)], [srow[r][r] for r in range(3)]


def opacity_points(spec):
    """`X:A,...` -> [(x, a)]."""
    pts = []
    for item in spec.split(","):
        x, a = item.split(":")
        pts.append((float(x), float(a)))
    return pts


def triangles(poly):
    """Triangles of a polydata of triangle strips and polygons."""
    from vtk.util.numpy_support import vtk_to_numpy

    n = 0
    for cells in (poly.GetStrips(), poly.GetPolys()):
        if cells.GetNumberOfCells():
            n += int((np.diff(vtk_to_numpy(cells.GetOffsetsArray())) - 2).clip(min=0).sum())
    return n


def gtubes_run(args, extra):
    cmd = [args.gtubes] + extra
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r.stdout, r.stderr


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gtubes", default="target/release/gtubes")
    ap.add_argument("--tracts", default="/work/shared/data/vtk/wma_brain_0001.vtk")
    ap.add_argument("--volume", required=True)
    ap.add_argument("--radius", type=float, default=0.4)
    ap.add_argument("--tf", default="0:0,0.3:0,1:0.05", help="opacity X:A,... (gtubes --volume-tf)")
    ap.add_argument("--unit", type=float, default=1.0, help="mm whose opacity A is (--volume-unit)")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--spp", type=int, default=16, help="samples of the saved gtubes image")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    os.environ.setdefault("LP_NUM_THREADS", str(a.threads))
    import vtk
    from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy

    vol, origin, spacing = read_nifti_u8(a.volume)
    nz, ny, nx = vol.shape
    lo, hi = (float(v) for v in np.percentile(vol, [2, 98], method="inverted_cdf"))
    if hi <= lo:
        lo, hi = float(vol.min()), float(vol.max())
    size = f"{a.size}x{a.size}"
    slices = ["--slice", "k=0.5", "--slice", "i=0.5"]
    common = [a.tracts, "--radius", str(a.radius), "--size", size, "--renderer", "scivis",
              "--threads", str(a.threads), "--volume", a.volume, "--volume-tf", a.tf,
              "--volume-unit", str(a.unit), "--volume-range", f"{lo},{hi}"] + slices
    # bench prints the camera on stderr.
    cam_line = [l for l in gtubes_run(a, ["bench"] + common + ["--frames", "1", "--print-camera"])[1].splitlines()
                if l.startswith("--camera-pos")][0].split()
    cam = dict(zip(cam_line[0::2], cam_line[1::2]))
    eye = [float(v) for v in cam["--camera-pos"].split(",")]
    target = [float(v) for v in cam["--camera-target"].split(",")]
    up = [float(v) for v in cam["--camera-up"].split(",")]
    fovy = float(cam["--fovy"])
    cam_flags = cam_line

    # ---- gtubes: timed 1-spp frames, then the saved image ----
    bench = json.loads(gtubes_run(a, ["bench"] + common + cam_flags + ["--frames", str(a.frames), "--json"])[0]
                       .strip().splitlines()[-1])
    g_png = os.path.join(a.out, "gtubes.png")
    gtubes_run(a, ["render"] + common + cam_flags + ["--spp", str(a.spp), "-o", g_png])

    # ---- VTK ----
    reader = vtk.vtkPolyDataReader()
    reader.SetFileName(a.tracts)
    reader.Update()
    tube = vtk.vtkTubeFilter()
    tube.SetInputConnection(reader.GetOutputPort())
    tube.SetRadius(a.radius)
    tube.SetNumberOfSides(12)
    tube.SetCapping(1)
    t0 = time.perf_counter()
    tube.Update()
    t_tess = time.perf_counter() - t0
    tmap = vtk.vtkPolyDataMapper()
    tmap.SetInputConnection(tube.GetOutputPort())
    tmap.ScalarVisibilityOff()
    tact = vtk.vtkActor()
    tact.SetMapper(tmap)
    tact.GetProperty().SetColor(0.9, 0.8, 0.6)

    img = vtk.vtkImageData()
    img.SetDimensions(nx, ny, nz)
    img.SetOrigin(*origin)
    img.SetSpacing(*spacing)
    arr = numpy_to_vtk(np.ascontiguousarray(vol).ravel(), deep=True, array_type=vtk.VTK_UNSIGNED_CHAR)
    arr.SetName("t1")
    img.GetPointData().SetScalars(arr)

    color = vtk.vtkColorTransferFunction()
    color.AddRGBPoint(lo, 0.0, 0.0, 0.0)
    color.AddRGBPoint(hi, 1.0, 1.0, 1.0)
    opac = vtk.vtkPiecewiseFunction()
    for x, alpha in opacity_points(a.tf):
        opac.AddPoint(lo + x * (hi - lo), alpha)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opac)
    prop.SetScalarOpacityUnitDistance(a.unit)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    vmap = vtk.vtkFixedPointVolumeRayCastMapper()
    vmap.SetInputData(img)
    vmap.SetNumberOfThreads(a.threads)
    vmap.AutoAdjustSampleDistancesOff()
    vmap.SetSampleDistance(min(spacing))
    vmap.SetImageSampleDistance(1.0)
    vact = vtk.vtkVolume()
    vact.SetMapper(vmap)
    vact.SetProperty(prop)

    def slice_actor(extent):
        wl = vtk.vtkImageMapToWindowLevelColors()
        wl.SetInputData(img)
        wl.SetWindow(hi - lo)
        wl.SetLevel(0.5 * (lo + hi))
        wl.SetOutputFormatToRGB()
        act = vtk.vtkImageActor()
        act.GetMapper().SetInputConnection(wl.GetOutputPort())
        act.SetDisplayExtent(*extent)
        act.InterpolateOn()
        return act

    k = round(0.5 * (nz - 1))
    i = round(0.5 * (nx - 1))
    ren = vtk.vtkRenderer()
    ren.SetBackground(0, 0, 0)
    ren.AddActor(tact)
    ren.AddActor(slice_actor((0, nx - 1, 0, ny - 1, k, k)))
    ren.AddActor(slice_actor((i, i, 0, ny - 1, 0, nz - 1)))
    ren.AddVolume(vact)
    rw = vtk.vtkRenderWindow()
    rw.SetOffScreenRendering(1)
    rw.SetMultiSamples(0)
    rw.AddRenderer(ren)
    rw.SetSize(a.size, a.size)
    vc = ren.GetActiveCamera()
    vc.SetPosition(*eye)
    vc.SetFocalPoint(*target)
    vc.SetViewUp(*up)
    vc.SetViewAngle(fovy)
    ren.ResetCameraClippingRange()

    walls, cpus = [], []
    for f in range(a.frames + 1):
        w0, c0 = time.perf_counter(), time.process_time()
        rw.Render()
        if f:
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
    w2i = vtk.vtkWindowToImageFilter()
    w2i.SetInput(rw)
    w2i.ReadFrontBufferOff()
    w2i.Update()
    v_png = os.path.join(a.out, "vtk.png")
    png = vtk.vtkPNGWriter()
    png.SetFileName(v_png)
    png.SetInputConnection(w2i.GetOutputPort())
    png.Write()

    # ---- side by side (gtubes left) ----
    def load(path):
        r = vtk.vtkPNGReader()
        r.SetFileName(path)
        r.Update()
        o = r.GetOutput()
        w, h, _ = o.GetDimensions()
        c = o.GetPointData().GetScalars().GetNumberOfComponents()
        return vtk_to_numpy(o.GetPointData().GetScalars()).reshape(h, w, c)[:, :, :3]

    both = np.concatenate([load(g_png), load(v_png)], axis=1)
    out = vtk.vtkImageData()
    out.SetDimensions(both.shape[1], both.shape[0], 1)
    sc = numpy_to_vtk(np.ascontiguousarray(both).reshape(-1, 3), deep=True, array_type=vtk.VTK_UNSIGNED_CHAR)
    out.GetPointData().SetScalars(sc)
    png = vtk.vtkPNGWriter()
    png.SetFileName(os.path.join(a.out, "side_by_side.png"))
    png.SetInputData(out)
    png.Write()

    res = dict(
        size=a.size, threads=a.threads, frames=a.frames, window=[lo, hi], tf=a.tf, unit_mm=a.unit,
        camera=cam_flags, vtk_version=vtk.vtkVersion.GetVTKVersion(), vtk_window=rw.GetClassName(),
        gtubes_frame_s=bench["frame_s"], gtubes_cpu_s=bench["cpu_s"],
        vtk_frame_s=float(np.median(walls)), vtk_cpu_s=float(np.median(cpus)),
        vtk_tessellate_s=t_tess, vtk_triangles=triangles(tube.GetOutput()),
    )
    json.dump(res, open(os.path.join(a.out, "result.json"), "w"), indent=1)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
