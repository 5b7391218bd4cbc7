"""Writes a synthetic 8-bit "T1" head volume for the volume benchmarks, as NIfTI-1 (.nii.gz).

/work/shared/data has no real 8-bit volume of the MNI 1 mm grid (197 x 233 x 189; its 8-bit
NIfTI files are 4 x 5 x 7 and 10 x 8 x 2 x 26), so the speed targets of issue #14 are measured
on this one: the MNI grid size, 1 mm isotropic voxels, axis-aligned RAS+ (sform code 2), centred
on a given world point (the tractogram's centre, so tubes and volume overlap):

* background 0 outside a head ellipsoid of radii 66 x 86 x 66 mm;
* "grey matter" 90 + 25 sin(y/9) cos(z/11) inside it;
* "white matter" 170 + 25 sin(z/7 + y/13) inside an inner ellipsoid of radii 50 x 68 x 48 mm.

About 18% of the voxels are in the head; under the default transfer function (0 below x = 0.3
of the 2nd-98th percentile window, here 0..187) the grey matter is faint (opacity ~0.013 per mm)
and the white matter denser (~0.04 per mm), and the background is skipped; a ray down the z axis
crosses 132 mm of head. Standard library only.

    python3 benchsuite/make_head_volume.py OUT.nii.gz [CX CY CZ]

Default centre: -0.166,2.914,-6.212 (the centre of wma_brain_0001.vtk's bounds).
"""
import gzip
import math
import struct
import sys


def main():
    out = sys.argv[1]
    cx, cy, cz = (float(a) for a in sys.argv[2:5]) if len(sys.argv) >= 5 else (-0.166, 2.914, -6.212)
    nx, ny, nz = 197, 233, 189
    ox, oy, oz = cx - (nx - 1) / 2, cy - (ny - 1) / 2, cz - (nz - 1) / 2
    hdr = bytearray(352)
    struct.pack_into("<i", hdr, 0, 348)
    struct.pack_into("<8h", hdr, 40, 3, nx, ny, nz, 1, 1, 1, 1)
    struct.pack_into("<hh", hdr, 70, 2, 8)  # datatype uint8, bitpix 8
    struct.pack_into("<8f", hdr, 76, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<fff", hdr, 108, 352.0, 1.0, 0.0)  # vox_offset, scl_slope, scl_inter
    struct.pack_into("<B", hdr, 123, 2)  # xyzt_units: mm
    struct.pack_into("<hh", hdr, 252, 0, 2)  # qform_code 0, sform_code 2
    struct.pack_into("<4f", hdr, 280, 1, 0, 0, ox)
    struct.pack_into("<4f", hdr, 296, 0, 1, 0, oy)
    struct.pack_into("<4f", hdr, 312, 0, 0, 1, oz)
    hdr[344:348] = b"n+1\0"
    data = bytearray(nx * ny * nz)
    A, B, C = 66.0, 86.0, 66.0  # head radii (mm)
    a, b, c = 50.0, 68.0, 48.0  # white matter radii
    for k in range(nz):
        z = oz + k - cz
        for j in range(ny):
            y = oy + j - cy
            row = (k * ny + j) * nx
            s = 1 - (y / B) ** 2 - (z / C) ** 2
            if s <= 0:
                continue
            gm = int(90 + 25 * math.sin(y / 9.0) * math.cos(z / 11.0))
            w = A * math.sqrt(s)
            i0 = max(0, int(math.ceil(cx - w - ox)))
            i1 = min(nx, int(math.floor(cx + w - ox)) + 1)
            data[row + i0 : row + i1] = bytes([gm]) * (i1 - i0)
            s2 = 1 - (y / b) ** 2 - (z / c) ** 2
            if s2 > 0:
                wm = int(170 + 25 * math.sin(z / 7.0 + y / 13.0))
                w2 = a * math.sqrt(s2)
                i0 = max(0, int(math.ceil(cx - w2 - ox)))
                i1 = min(nx, int(math.floor(cx + w2 - ox)) + 1)
                data[row + i0 : row + i1] = bytes([wm]) * (i1 - i0)
    with gzip.open(out, "wb", compresslevel=1) as f:
        f.write(bytes(hdr) + bytes(data))


if __name__ == "__main__":
    main()
