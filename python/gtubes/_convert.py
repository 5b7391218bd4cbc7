"""Converters from the Python libraries of neuroscience, tractography and flow visualisation
to :class:`gtubes.Tubes`. Each imports its library only when called, builds flat numpy
arrays with no per-point Python loop (loops run over neurons, sections or lines at most),
and hands them to ``Tubes`` / ``Tubes.from_lines``, which validate them in Rust.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from ._gtubes import Tubes

Radius = Union[None, float, str, np.ndarray]


def _concat_trees(parts: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Joins trees (points, radii, parents with -1 roots, optional types) with offset parents."""
    offset = 0
    parents = []
    for p in parts:
        par = np.asarray(p["parents"], dtype=np.int64)
        parents.append(np.where(par < 0, -1, par + offset))
        offset += len(par)
    out = {
        "points": np.concatenate([p["points"] for p in parts]) if parts else np.zeros((0, 3), np.float32),
        "radii": np.concatenate([p["radii"] for p in parts]) if parts else np.zeros(0, np.float32),
        "parents": np.concatenate(parents) if parts else np.zeros(0, np.int64),
    }
    if parts and all(p.get("types") is not None for p in parts):
        out["types"] = np.concatenate([p["types"] for p in parts])
    return out


def _navis_one(neuron: Any, radius: Optional[float]) -> Dict[str, Any]:
    nodes = neuron.nodes
    ids = nodes["node_id"].to_numpy(dtype=np.int64)
    parent_ids = nodes["parent_id"].to_numpy(dtype=np.int64)
    points = nodes[["x", "y", "z"]].to_numpy()
    if "radius" in nodes.columns:
        r = nodes["radius"].to_numpy(dtype=np.float64, na_value=np.nan)
    else:
        r = np.full(len(ids), np.nan)
    missing = ~np.isfinite(r)
    if missing.any():
        if radius is None:
            i = int(np.flatnonzero(missing)[0])
            raise ValueError(
                f"{getattr(neuron, 'name', 'neuron')}: node {ids[i]} (row {i}) has no radius; "
                "pass radius= for nodes without one"
            )
        r = np.where(missing, radius, r)
    # parent_id holds node ids, not rows, and the table need not be sorted parents-first:
    # map ids to rows with one sort (no Python loop).
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    if len(sorted_ids) > 1 and (sorted_ids[1:] == sorted_ids[:-1]).any():
        k = int(np.flatnonzero(sorted_ids[1:] == sorted_ids[:-1])[0])
        raise ValueError(f"node id {sorted_ids[k]} appears twice")
    root = parent_ids < 0
    pos = np.searchsorted(sorted_ids, parent_ids)
    pos_c = np.clip(pos, 0, max(len(ids) - 1, 0))
    found = (pos < len(ids)) & (sorted_ids[pos_c] == parent_ids) if len(ids) else root
    bad = ~root & ~found
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"point {i}: node {ids[i]} names parent {parent_ids[i]}, which is not a node")
    parents = np.where(root, -1, order[pos_c])
    types = None
    if "label" in nodes.columns:
        try:
            types = nodes["label"].to_numpy(dtype=np.int64)
        except (TypeError, ValueError):
            types = None
    return {"points": points, "radii": r, "parents": parents, "types": types}


def from_navis(neuron_or_list: Any, radius: Optional[float] = None) -> Tubes:
    """A navis ``TreeNeuron`` or ``NeuronList`` (or a list of TreeNeurons) as one ``Tubes``.

    The node table's ``x, y, z, radius`` become the spheres and ``parent_id`` (node ids,
    mapped to rows with a sort: the table need not be ordered parents-first) the links.
    ``radius``: used for nodes whose radius is missing (NaN); without it such a node raises
    ``ValueError``. The SWC ``label`` column, where present, gives the types
    (``color_by="type"``). Several neurons become one tree each (``color_by="line"`` colours
    them apart). Units are the neuron's (``neuron.units``, e.g. 8 nm for hemibrain).
    """
    import navis  # noqa: F401  (imported only when called)

    single = isinstance(neuron_or_list, navis.TreeNeuron)
    items = [neuron_or_list] if single else list(neuron_or_list)
    if not items:
        raise ValueError("from_navis: no neurons given")
    for k, n in enumerate(items):
        if not hasattr(n, "nodes"):
            raise TypeError(f"item {k}: expected a navis TreeNeuron, got {type(n).__name__}")
    a = _concat_trees([_navis_one(n, radius) for n in items])
    return Tubes(a["points"], a["radii"], a["parents"], types=a.get("types"))


def from_morphio(morphology: Any, soma: bool = True) -> Tubes:
    """A MorphIO ``Morphology`` (or a path MorphIO reads: .swc, .asc, .h5) as ``Tubes``.

    MorphIO stores diameters (halved here), keeps the soma apart and starts each child
    section with a copy of its parent's last point; that copy is dropped, so the child links
    to the parent's last point and no zero-length link is made. With ``soma=True`` the soma's
    points come first (a chain: one sphere for a single-point soma) and every root section
    links to soma point 0, as the SWC file does. Types: soma 1, then each section's type.
    """
    import morphio  # noqa: F401  (imported only when called)

    m = morphology
    if isinstance(m, (str, bytes)) or hasattr(m, "__fspath__"):
        m = morphio.Morphology(str(m))
    pts = np.asarray(m.points, dtype=np.float64)
    rad = np.asarray(m.diameters, dtype=np.float64) / 2.0
    off = np.asarray(m.section_offsets, dtype=np.int64)
    stypes = np.asarray(m.section_types, dtype=np.int64)
    nsec = len(off) - 1
    # Parent section of each section (-1 for roots): one Python step per section, not point.
    psec = np.full(nsec, -1, dtype=np.int64)
    for s in m.iter():
        if not s.is_root:
            psec[s.id] = s.parent.id
    n = len(pts)
    parents = np.arange(n, dtype=np.int64) - 1
    first = off[:-1]
    last_of_parent = np.where(psec >= 0, off[np.maximum(psec, 0) + 1] - 1, -1)
    child = psec >= 0
    # A child's first point duplicating its parent's last point is dropped.
    dup = np.zeros(n, dtype=bool)
    if child.any():
        same = np.all(pts[first[child]] == pts[last_of_parent[child]], axis=1) & (
            rad[first[child]] == rad[last_of_parent[child]]
        )
        dup[first[child][same]] = True
    # Where a child's first point is kept, it links to the parent's last point.
    parents[first] = np.where(child, last_of_parent, -1)
    # The point after a dropped one links to what the dropped one linked to.
    after = first[child][dup[first[child]]] + 1
    parents[after] = parents[after - 1]
    types = np.repeat(stypes, np.diff(off))
    keep = ~dup
    new_index = np.cumsum(keep) - 1
    par = parents[keep]
    par = np.where(par >= 0, new_index[np.maximum(par, 0)], -1)
    p, r, t = pts[keep], rad[keep], types[keep]
    roots = par < 0
    if soma and len(m.soma.points) > 0:
        sp = np.asarray(m.soma.points, dtype=np.float64)
        sr = np.asarray(m.soma.diameters, dtype=np.float64) / 2.0
        k = len(sp)
        spar = np.arange(k, dtype=np.int64) - 1
        par = np.where(roots, 0, par + k)
        p = np.concatenate([sp, p])
        r = np.concatenate([sr, r])
        t = np.concatenate([np.ones(k, dtype=np.int64), t])
        par = np.concatenate([spar, par])
    return Tubes(p, r, par, types=t)


def _sequence_arrays(seq: Any):
    """Flat points and line starts of a nibabel ArraySequence (DIPY's Streamlines), without a
    copy when its buffer is contiguous and in order."""
    data = np.asarray(seq._data)
    offsets = np.asarray(seq._offsets, dtype=np.int64)
    lengths = np.asarray(seq._lengths, dtype=np.int64)
    total = int(lengths.sum())
    contiguous = len(offsets) == 0 or (
        offsets[0] == 0 and np.array_equal(offsets[1:], np.cumsum(lengths)[:-1])
    )
    if contiguous and len(data) >= total:
        return data[:total], offsets
    flat = seq.get_data()
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]) if len(lengths) else lengths
    return flat, starts


def from_streamlines(streamlines: Any, radius: Radius = None) -> Tubes:
    """Streamlines as ``Tubes``: a nibabel ``ArraySequence`` or DIPY ``Streamlines``, a
    nibabel ``Tractogram`` or loaded ``TrkFile``/``TckFile``, a DIPY ``StatefulTractogram``
    (in the space it is in), or a list of (n_i, 3) arrays.

    One line per streamline (parents made in Rust from the offsets, no Python loop); empty
    streamlines are dropped. ``radius``: a scalar, an array per point, or ``None`` for the
    CLI readers' default (a tenth of the median step). ``data_per_point`` and
    ``data_per_streamline`` of a tractogram become attributes (``color_by="fa"``).
    """
    obj = streamlines
    attrs: Dict[str, np.ndarray] = {}
    tractogram = getattr(obj, "tractogram", None)
    if tractogram is not None and hasattr(tractogram, "streamlines"):
        obj = tractogram
    if hasattr(obj, "streamlines") and not hasattr(obj, "_offsets"):
        for name, values in dict(getattr(obj, "data_per_point", {}) or {}).items():
            attrs[name] = np.asarray(values.get_data() if hasattr(values, "get_data") else values)
        for name, values in dict(getattr(obj, "data_per_streamline", {}) or {}).items():
            attrs[name] = np.asarray(values)
        obj = obj.streamlines
    if hasattr(obj, "_offsets") and hasattr(obj, "_data"):
        lengths = np.asarray(obj._lengths, dtype=np.int64)
        points, starts = _sequence_arrays(obj)
    else:
        lines = [np.asarray(s, dtype=np.float64).reshape(-1, 3) for s in obj]
        lengths = np.array([len(s) for s in lines], dtype=np.int64)
        points = np.concatenate(lines) if lines else np.zeros((0, 3))
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]) if len(lines) else lengths
    nonempty = lengths > 0
    if not nonempty.all():
        # Empty streamlines have no point to be a root: drop them with their per-line rows.
        starts = starts[nonempty]
        n_lines, n_points = len(nonempty), len(points)
        attrs = {
            k: (v[nonempty] if len(v) == n_lines and len(v) != n_points else v)
            for k, v in attrs.items()
        }
    return Tubes.from_lines(points, starts, radius, attributes=attrs or None)


def from_trx(trx: Any, radius: Radius = None) -> Tubes:
    """A TRX file (trx-python ``TrxFile``, or a path) as ``Tubes``: the memory-mapped
    positions and offsets are read in place; ``data_per_vertex`` and
    ``data_per_streamline`` become attributes. Positions are in RAS+ mm, as TRX stores them.
    """
    if isinstance(trx, (str, bytes)) or hasattr(trx, "__fspath__"):
        from trx.trx_file_memmap import load as trx_load

        trx = trx_load(str(trx))
    seq = trx.streamlines
    points, starts = _sequence_arrays(seq)
    lengths = np.asarray(seq._lengths, dtype=np.int64)
    attrs: Dict[str, np.ndarray] = {}
    for name, values in dict(getattr(trx, "data_per_vertex", {}) or {}).items():
        v = values.get_data() if hasattr(values, "get_data") else np.asarray(values)
        attrs[name] = np.asarray(v, dtype=np.float64)
    for name, values in dict(getattr(trx, "data_per_streamline", {}) or {}).items():
        attrs[name] = np.asarray(values, dtype=np.float64)
    nonempty = lengths > 0
    if not nonempty.all():
        starts = starts[nonempty]
        attrs = {k: (v[nonempty] if len(v) == len(nonempty) else v) for k, v in attrs.items()}
    return Tubes.from_lines(np.asarray(points), starts, radius, attributes=attrs or None)


def from_pyvista(polydata: Any, radius: Radius = "radius") -> Tubes:
    """A PyVista ``PolyData`` with line cells as ``Tubes``: one line per cell (polylines),
    read from VTK's offsets and connectivity arrays with no Python loop. ``radius``: the name
    of a point array (``"radius"`` by default; the CLI's default radius when it is absent),
    a scalar, or an array per point. The other point arrays become attributes.
    """
    import pyvista as pv

    lines = polydata.GetLines()
    offsets = pv.convert_array(lines.GetOffsetsArray()).astype(np.int64)
    conn = pv.convert_array(lines.GetConnectivityArray()).astype(np.int64)
    pts = np.asarray(polydata.points)[conn]
    starts = offsets[:-1]
    nonempty = np.diff(offsets) > 0
    starts = starts[nonempty]
    r: Radius = radius
    attrs: Dict[str, np.ndarray] = {}
    for name in polydata.point_data.keys():
        a = np.asarray(polydata.point_data[name])
        if a.dtype.kind in "fiu" and a.ndim in (1, 2):
            attrs[name] = a[conn]
    if isinstance(radius, str):
        r = attrs.pop(radius, None)
    return Tubes.from_lines(pts, starts, r, attributes=attrs or None)
