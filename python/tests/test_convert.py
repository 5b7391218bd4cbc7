"""Converters against the real packages and real files: each skips, saying why, when its
package is not installed; the others run."""

import numpy as np
import pytest

import gtubes


def sorted_rows(a):
    a = np.asarray(a, dtype=np.float64)
    return a[np.lexsort(a.T[::-1])]


def same_geometry(ours, theirs):
    """The summary keys of `gtubes info --json` that describe geometry."""
    keys = ["points", "links", "roots", "bifurcations", "bounds", "radius_min", "radius_max", "cylinders", "cones", "degenerate"]
    return {k: ours[k] for k in keys} == {k: theirs[k] for k in keys}


def test_navis_swc_counts_and_bounds_equal_gtubes_info(shared, cli_info):
    navis = pytest.importorskip("navis", reason="navis is not installed")
    files = sorted((shared / "swc").glob("navis_*.swc"))
    assert len(files) == 4
    neurons = []
    for f in files:
        n = navis.read_swc(str(f))
        neurons.append(n)
        ours = gtubes.Scene(gtubes.from_navis(n)).info()
        assert same_geometry(ours, cli_info(str(f))), f.name
    # A NeuronList: one tree per neuron, every point kept.
    t = gtubes.from_navis(navis.NeuronList(neurons))
    assert len(t) == sum(len(n.nodes) for n in neurons) and t.n_lines == 4


def test_navis_unsorted_node_table_and_missing_parent():
    navis = pytest.importorskip("navis", reason="navis is not installed")
    import pandas as pd

    nodes = pd.DataFrame({
        "node_id": [10, 3, 7], "parent_id": [3, -1, 10],
        "x": [1.0, 0.0, 2.0], "y": [0.0] * 3, "z": [0.0] * 3, "radius": [0.5, 0.5, 0.5],
    })
    t = gtubes.from_navis(navis.TreeNeuron(nodes))
    np.testing.assert_array_equal(t.parents, [1, -1, 0])
    nodes.loc[2, "parent_id"] = 99
    with pytest.raises(ValueError, match="point 2: node 7 names parent 99, which is not a node"):
        gtubes.from_navis(navis.TreeNeuron(nodes))


@pytest.mark.parametrize("rel", ["trk/dipy_tracks300.trk", "trk/nibabel_complex.trk", "trk/nibabel_standard.LPS.trk", "tck/mrtrix_test_data_tracks.tck", "tck/nibabel_standard.tck"])
def test_nibabel_streamlines_equal_the_cli_reader(data, rel):
    nib = pytest.importorskip("nibabel", reason="nibabel is not installed")
    path = data / rel
    f = nib.streamlines.load(str(path))
    ours = gtubes.from_streamlines(f)
    cli = gtubes.load(path)
    assert (len(ours), ours.n_lines) == (len(cli), cli.n_lines)
    # nibabel maps .trk voxmm to RAS+ mm in float64 and stores float32, the reader in float32:
    # the same points to the last bits of float32.
    np.testing.assert_allclose(ours.points, cli.points, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(ours.parents, cli.parents)
    # The ArraySequence itself, and a plain list of arrays, give the same tubes.
    seq = gtubes.from_streamlines(f.streamlines)
    np.testing.assert_array_equal(seq.points, ours.points)
    lst = gtubes.from_streamlines([np.asarray(s) for s in f.streamlines])
    np.testing.assert_array_equal(lst.parents, ours.parents)
    # Per-point data became attributes.
    for name in f.tractogram.data_per_point:
        assert name in ours.attribute_names


def test_trx_equals_the_cli_reader(data):
    pytest.importorskip("trx", reason="trx-python is not installed")
    from trx.trx_file_memmap import load

    for rel in ["trx/derived_trxpy_dipy_tracks300.trx", "trx/derived_trxpy_nibabel_complex_f16_u64.trx"]:
        path = data / rel
        trx = load(str(path))
        ours = gtubes.from_trx(trx)
        cli = gtubes.load(path)
        np.testing.assert_array_equal(ours.points, cli.points)
        np.testing.assert_array_equal(ours.parents, cli.parents)
        assert sorted(ours.attribute_names) == sorted(cli.attribute_names), rel
        assert gtubes.from_trx(str(path)).n_lines == cli.n_lines
        trx.close()


def test_pyvista_polydata_equals_the_cli_reader(data):
    pv = pytest.importorskip("pyvista", reason="pyvista (VTK) is not installed")
    for rel in ["vtk/derived_vtk9_v51_ascii_mrtrix_tracks.vtk", "vtk/derived_vtk9_v42_ascii_nibabel_complex_pointdata.vtk"]:
        path = data / rel
        mesh = pv.read(str(path))
        ours = gtubes.from_pyvista(mesh, radius=0.25)
        cli = gtubes.load(path, radius=0.25)
        np.testing.assert_array_equal(ours.points, cli.points)
        np.testing.assert_array_equal(ours.parents, cli.parents)
        assert set(ours.attribute_names) <= set(cli.attribute_names) | set(mesh.point_data.keys())


@pytest.mark.parametrize("rel", ["swc/morphio_simple.swc", "swc/neurom_Neuron.swc", "swc/morphio_nrn_ordering.swc"])
def test_morphio_soma_and_sections_equal_the_swc(data, cli_info, rel):
    morphio = pytest.importorskip("morphio", reason="morphio is not installed")
    path = data / rel
    m = morphio.Morphology(str(path))
    ours = gtubes.from_morphio(m)
    cli = gtubes.load(path)
    # The duplicated junction points are dropped and the soma comes back: the SWC's samples.
    assert (len(ours), ours.n_links) == (len(cli), cli.n_links)
    np.testing.assert_array_equal(sorted_rows(ours.points), sorted_rows(cli.points))
    np.testing.assert_allclose(np.sort(ours.radii), np.sort(cli.radii), rtol=1e-6)
    info = gtubes.Scene(ours).info()
    assert info["bounds"] == cli_info(str(path))["bounds"]
    # Types: the soma is type 1.
    assert ours.swc_types[0] == 1
    # From a path as well.
    assert len(gtubes.from_morphio(str(path))) == len(ours)
