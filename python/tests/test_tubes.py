"""Tubes from numpy: dtypes, shapes, validation errors naming the point, from_lines."""

import numpy as np
import pytest

import gtubes


def chain(n=4, dtype=np.float64):
    pts = np.stack([np.arange(n, dtype=dtype), np.zeros(n, dtype), np.zeros(n, dtype)], axis=1)
    par = np.arange(n) - 1
    return pts, par


def test_dtypes_and_round_trip():
    for dt in (np.float32, np.float64, np.int32):
        pts, par = chain(5, dt)
        t = gtubes.Tubes(pts, 0.25, par.astype(np.int32))
        assert len(t) == 5 and t.n_links == 4 and t.n_lines == 1
        np.testing.assert_array_equal(t.points, pts.astype(np.float32))
        np.testing.assert_array_equal(t.radii, np.full(5, 0.25, np.float32))
        np.testing.assert_array_equal(t.parents, par)
    # Non-contiguous views are read through their strides.
    big = np.zeros((10, 6))
    big[:, 0] = np.arange(10)
    view = big[::2, ::2]
    t = gtubes.Tubes(view, np.ones(5), np.arange(5) - 1)
    np.testing.assert_array_equal(t.points[:, 0], [0, 2, 4, 6, 8])
    # Bounds include the radii.
    t = gtubes.Tubes(*chain(3)[:1], radii=[0.5, 1.0, 0.5], parents=[-1, 0, 1])
    (lo, hi) = t.bounds
    # Conservative (rounded outwards) bounds of the spheres.
    assert lo == pytest.approx((-0.5, -1.0, -1.0), rel=1e-5) and hi == pytest.approx((2.5, 1.0, 1.0), rel=1e-5)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda p, r, q: p.__setitem__((2, 1), np.nan), "point 2: position is NaN or infinite"),
        (lambda p, r, q: p.__setitem__((3, 0), np.inf), "point 3: position is NaN or infinite"),
        (lambda p, r, q: r.__setitem__(1, -0.5), "point 1: negative radius -0.5"),
        (lambda p, r, q: r.__setitem__(0, np.nan), "point 0: radius is NaN or infinite"),
        (lambda p, r, q: q.__setitem__(2, 7), "point 2: predecessor 7 is out of range"),
        (lambda p, r, q: q.__setitem__(3, -5), None),  # any negative starts a line
        (lambda p, r, q: (q.__setitem__(0, 3)), "predecessor chain forms a cycle"),
        (lambda p, r, q: p.__setitem__((1, 2), 1e39), "point 1: position is NaN or infinite"),
    ],
)
def test_bad_input_names_the_point(mutate, message):
    pts, par = chain(4)
    r = np.full(4, 0.1)
    mutate(pts, r, par)
    if message is None:
        assert gtubes.Tubes(pts, r, par).n_lines == 2
        return
    with pytest.raises(ValueError) as e:
        gtubes.Tubes(pts, r, par)
    assert message in str(e.value)


def test_float_parents_are_refused():
    pts, _ = chain(3)
    with pytest.raises(ValueError, match=r"point 1: -1.5 is not an index"):
        gtubes.Tubes(pts, 0.1, np.array([-1.0, -1.5, 1.0]))
    with pytest.raises(ValueError, match="expected an integer array, got dtype float64"):
        gtubes.Tubes(pts, 0.1, np.array([-1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="expected an integer array"):
        gtubes.Tubes(pts, 0.1, np.array([True, False, True]))
    # uint64 beyond int64 is out of range, not wrapped to a negative root.
    with pytest.raises(ValueError, match="point 2: predecessor is out of range"):
        gtubes.Tubes(pts, 0.1, np.array([0, 0, 2**63 + 5], dtype=np.uint64))


def test_shapes_are_checked():
    pts, par = chain(4)
    with pytest.raises(ValueError, match=r"points: expected shape \(N, 3\)"):
        gtubes.Tubes(pts[:, :2], 0.1, par)
    with pytest.raises(ValueError, match=r"radii: expected a scalar or shape \(4,\)"):
        gtubes.Tubes(pts, np.ones(3), par)
    with pytest.raises(ValueError, match=r"parents: expected shape \(4,\)"):
        gtubes.Tubes(pts, 0.1, par[:3])
    with pytest.raises(ValueError, match="points: expected real numbers"):
        gtubes.Tubes(np.array([["a", "b", "c"]]), 0.1, [-1])
    with pytest.raises(ValueError, match=r"colors: expected shape \(4, 3\) or \(4, 4\)"):
        gtubes.Tubes(pts, 0.1, par, colors=np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"colors: point 1: colour"):
        gtubes.Tubes(pts, 0.1, par, colors=np.array([[0, 0, 0], [2, 0, 0], [0, 0, 0], [0, 0, 0]], float))
    with pytest.raises(ValueError, match="point 2: opacity 1.5 is outside"):
        gtubes.Tubes(pts, 0.1, par, opacity=np.array([1, 1, 1.5, 1]))
    with pytest.raises(ValueError, match="attributes\\[\"fa\"\\]: 3 rows, but there are 4 points and 1 lines"):
        gtubes.Tubes(pts, 0.1, par, attributes={"fa": np.ones(3)})


def test_from_lines_offsets_with_or_without_the_end():
    pts = np.random.default_rng(1).normal(size=(10, 3))
    a = gtubes.Tubes.from_lines(pts, [0, 3, 7], radius=0.2)
    b = gtubes.Tubes.from_lines(pts, np.array([0, 3, 7, 10]), radius=0.2)
    np.testing.assert_array_equal(a.parents, b.parents)
    np.testing.assert_array_equal(a.parents, [-1, 0, 1, -1, 3, 4, 5, -1, 7, 8])
    assert a.n_lines == 3
    # Without a radius: the readers' default, a tenth of the median step.
    c = gtubes.Tubes.from_lines(pts, [0, 3, 7])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)[np.array([0, 1, 3, 4, 5, 7, 8])]
    assert c.radii[0] == pytest.approx(0.1 * np.sort(steps)[len(steps) // 2], rel=1e-6)
    with pytest.raises(ValueError, match="offsets: the first line must start at point 0"):
        gtubes.Tubes.from_lines(pts, [1, 3])
    with pytest.raises(ValueError, match="offsets: line 2 starts at point 2 before line 1"):
        gtubes.Tubes.from_lines(pts, [0, 5, 2])
    with pytest.raises(ValueError, match="offsets: line 1 starts at point 12, outside the 10 points"):
        gtubes.Tubes.from_lines(pts, [0, 12])
    with pytest.raises(ValueError, match="expected an integer array"):
        gtubes.Tubes.from_lines(pts, [0.0, 3.5])


def test_colors_attributes_types():
    pts, par = chain(4)
    rgb8 = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]], np.uint8)
    t = gtubes.Tubes(pts, 0.1, par, colors=rgb8, attributes={"fa": np.linspace(0, 1, 4), "v": np.ones((4, 3))}, types=[1, 3, 3, 2])
    assert t.attribute_names == ["fa", "v"]
    np.testing.assert_array_equal(t.swc_types, [1, 3, 3, 2])
    # An attribute with one row per line is per line.
    t2 = gtubes.Tubes.from_lines(np.zeros((5, 3)) + np.arange(5)[:, None], [0, 2], radius=0.1, attributes={"w": [1.0, 2.0]})
    assert t2.attribute_names == ["w"]
