"""Scene and renders against the CLI: depth bit for bit, colour, info(), settings, interrupts."""

import _thread
import signal
import threading
import time

import numpy as np
import pytest

import gtubes

SIZE = (96, 72)


def read_npy(path):
    return np.load(path)


@pytest.mark.parametrize("rel", ["swc/neurom_Neuron.swc", "tck/mrtrix_test_data_tracks.tck", "trk/dipy_tracks300.trk"])
def test_depth_equals_the_cli_bit_for_bit(cli, data, tmp_path, rel):
    path = data / rel
    scene = gtubes.Scene(gtubes.load(path))
    # The CLI's default camera (the tight fit) ...
    cli("render", path, "-o", tmp_path / "a.png", "--size", "%dx%d" % SIZE, "--depth", tmp_path / "d.npy")
    ours = scene.depth(scene.camera(SIZE), SIZE)
    theirs = read_npy(tmp_path / "d.npy")
    assert ours.dtype == np.float32 and ours.shape == (SIZE[1], SIZE[0])
    assert np.isfinite(ours).sum() > 100, "the data is in view"
    assert np.array_equal(ours, theirs), "depth differs from the CLI's --depth"
    # ... and an explicit camera, orbited, given to the CLI as flags.
    cam = gtubes.Camera.fit(scene, view="sagittal", size=SIZE).orbit(30, elevation=10)
    cli("render", path, "-o", tmp_path / "b.png", "--size", "%dx%d" % SIZE, "--depth", tmp_path / "e.npy", *cam.to_args().split())
    assert np.array_equal(scene.depth(cam, SIZE), read_npy(tmp_path / "e.npy"))


def test_colour_and_aovs_equal_the_cli(cli, data, tmp_path):
    path = data / "tck" / "mrtrix_test_data_tracks.tck"
    scene = gtubes.Scene(gtubes.load(path), color_by="direction", radius=0.3)
    cam = scene.camera(SIZE)
    cli(
        "render", path, "-o", tmp_path / "c.npy", "--size", "%dx%d" % SIZE, "--color-by", "direction",
        "--radius", "0.3", "--renderer", "scivis", "--spp", "3", "--seed", "5",
        "--normal", tmp_path / "n.npy", "--albedo", tmp_path / "al.npy", "--surface-count", tmp_path / "s.npy",
    )
    img = scene.render(cam, SIZE, renderer="scivis", spp=3, seed=5)
    assert isinstance(img, gtubes.Image) and img.shape == (SIZE[1], SIZE[0], 4) and img.dtype == np.float32
    assert np.array_equal(np.asarray(img)[..., :3], read_npy(tmp_path / "c.npy"))
    hit = np.isfinite(scene.depth(cam, SIZE))
    assert np.array_equal(img[..., 3], hit.astype(np.float32))
    assert np.array_equal(scene.normal(cam, SIZE, renderer="scivis", spp=3, seed=5), read_npy(tmp_path / "n.npy"))
    assert np.array_equal(scene.albedo(cam, SIZE, renderer="scivis", spp=3, seed=5), read_npy(tmp_path / "al.npy"))
    assert np.array_equal(scene.surface_count(cam, SIZE), read_npy(tmp_path / "s.npy"))
    # Direction colours: the albedo of a hit is |d| of its link, so not grey.
    alb = scene.albedo(cam, SIZE)[hit]
    assert (alb.max(axis=1) - alb.min(axis=1)).mean() > 0.2


def test_info_has_the_cli_keys_and_values(cli_info, data):
    for rel in ["swc/neurom_Neuron.swc", "trk/nibabel_complex.trk", "trx/derived_trxpy_dipy_tracks300.trx"]:
        path = str(data / rel)
        theirs = cli_info(path)
        ours = gtubes.Scene(gtubes.load(path)).info()
        assert ours == theirs, rel
    # Arrays: the same summary keys, the file keys from the arrays.
    t = gtubes.Tubes(np.eye(3), 0.1, [-1, 0, 1], attributes={"fa": [0.1, 0.5, 0.9]})
    info = gtubes.Scene(t).info()
    assert set(theirs) == set(info)
    assert (info["points"], info["links"], info["lines"], info["header"]) == (3, 2, 1, None)
    assert info["attributes"] == [{"name": "fa", "per": "point", "components": 1, "type": "float32", "min": 0.1, "max": 0.9}]


def test_style_keywords_are_the_cli_flags(cli_info, data):
    path = str(data / "swc" / "neurom_Neuron.swc")
    ours = gtubes.Scene(gtubes.load(path), radius=2.5, types="dendrite").info()
    assert ours == cli_info(path, "--radius", "2.5", "--types", "dendrite")
    # load(**options) keeps them as defaults; Scene's keywords replace them.
    t = gtubes.load(path, radius=2.5)
    assert gtubes.Scene(t).info()["radius_max"] == 2.5
    assert gtubes.Scene(t, radius=1.0).info()["radius_max"] == 1.0
    with pytest.raises(ValueError, match="radius=`-1` is not a positive number"):
        gtubes.Scene(t, radius=-1)
    with pytest.raises(TypeError, match="unexpected keyword argument `colour`"):
        gtubes.Scene(t, colour="red")
    with pytest.raises(ValueError, match="color_by|attribute"):
        gtubes.Scene(t, color_by="no_such_attribute")


def test_render_settings_are_checked():
    t = gtubes.Tubes(np.array([[0, 0, 0], [1, 0, 0.0]]), 0.3, [-1, 0])
    scene = gtubes.Scene(t)
    cam = scene.camera(SIZE)
    with pytest.raises(ValueError, match="--ao-samples is used by --renderer scivis only"):
        scene.render(cam, SIZE, ao_samples=4)
    with pytest.raises(ValueError, match="renderer: `fast` is not one of raycast, scivis, pathtracer"):
        scene.render(cam, SIZE, renderer="fast")
    with pytest.raises(ValueError, match="image size 0x72"):
        scene.render(cam, (0, 72))
    with pytest.raises(TypeError, match="style options go to gtubes.Scene"):
        scene.render(cam, SIZE, color_by="direction")
    with pytest.raises(ValueError, match="invalid camera"):
        gtubes.Camera((0, 0, 1), (0, 0, 1))
    img = scene.render(cam, SIZE, renderer="pathtracer", spp=2, background=(0.1, 0.2, 0.3), light=["sky:gradient"])
    assert img.shape == (72, 96, 4)
    srgb = gtubes.to_srgb8(img)
    assert srgb.dtype == np.uint8 and srgb.shape == (72, 96, 4)
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert scene._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"


def test_opacity_and_several_tube_sets():
    a = gtubes.Tubes(np.array([[0, 0, 0], [4, 0, 0.0]]), 0.5, [-1, 0])
    b = gtubes.Tubes(np.array([[0, 0, -3], [4, 0, -3.0]]), 0.5, [-1, 0])
    both = gtubes.Scene([a, b], color=(1, 0, 0))
    cam = gtubes.Camera((2, 0, 10), (2, 0, 0), fovy=30)
    opaque = both.render(cam, SIZE)
    glass = gtubes.Scene([a, b], color=(1, 0, 0), opacity=0.3).render(cam, SIZE)
    c = (SIZE[1] // 2, SIZE[0] // 2)
    assert opaque[c][0] > glass[c][0] > 0
    assert both.info()["points"] == 4
    assert len(both) == 4 and both.n_links == 2


def test_gil_is_released_and_ctrl_c_interrupts():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(200_000, 3)).cumsum(axis=0)
    t = gtubes.Tubes.from_lines(pts, np.arange(0, len(pts), 1000), radius=0.5)
    scene = gtubes.Scene(t)
    cam = scene.camera((400, 300))
    # Another Python thread runs while a render holds no GIL.
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.001)

    th = threading.Thread(target=tick)
    th.start()
    t0 = time.perf_counter()
    scene.render(cam, (400, 300), renderer="scivis", spp=2)
    one = time.perf_counter() - t0
    stop.set()
    th.join()
    assert len(ticks) > 5, "the GIL was held during the render"
    # Ctrl+C (simulated: the SIGINT flag Python's handler sets) stops a long render early.
    # A process started in the background by a shell without job control inherits SIGINT
    # ignored, Python then installs no handler and `interrupt_main` does nothing: install
    # Python's own handler for this test, as an interactive session has it.
    saved = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer = threading.Timer(0.3, _thread.interrupt_main)
        timer.start()
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            scene.render(cam, (400, 300), renderer="scivis", spp=1000)
        took = time.perf_counter() - t0
        timer.join()
    finally:
        signal.signal(signal.SIGINT, saved)
    assert took < 0.3 + max(2.0, 2 * one), f"the interrupt took {took:.2f} s"
    # The scene still renders afterwards.
    assert scene.depth(cam, (40, 30)).shape == (30, 40)


def test_show_without_display_raises(monkeypatch):
    for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(k, raising=False)
    scene = gtubes.Scene(gtubes.Tubes(np.zeros((1, 3)), 1.0, [-1]))
    with pytest.raises(RuntimeError, match="no display"):
        scene.show()


def test_scene_file(cli, tmp_path, data):
    swc = data / "swc" / "neurom_Neuron.swc"
    toml = tmp_path / "s.toml"
    toml.write_text(f'[[data]]\nfile = "{swc}"\nradius = 2.0\ncolor = [0.2, 0.4, 0.9]\n\n[camera]\nview = "sagittal"\n\n[render]\nsize = [96, 72]\n')
    t = gtubes.load(toml)
    scene = gtubes.Scene(t)
    cli("render", toml, "-o", tmp_path / "x.png", "--depth", tmp_path / "d.npy")
    assert np.array_equal(scene.depth(scene.camera(SIZE), SIZE), np.load(tmp_path / "d.npy"))
    assert gtubes.Scene(t, radius=3.0).info()["radius_max"] == 3.0


def test_bad_files_name_the_file(tmp_path):
    bad = tmp_path / "bad.swc"
    bad.write_text("1 1 0 0 0 1 -1\n2 3 0 x 0 1 1\n")
    with pytest.raises(ValueError, match=r"bad.swc:2"):
        gtubes.load(bad)
    with pytest.raises(OSError):
        gtubes.load(tmp_path / "missing.swc")


def test_context_scene_file_equals_the_cli(cli, tmp_path, data):
    """A scene file with a mesh, a volume's slice and a clip: the CLI's composition, camera fit
    (tubes, mesh, slice) and AOVs, bit for bit."""
    obj = tmp_path / "quad.obj"
    obj.write_text("v -0.5 6 0\nv 3.5 6 0\nv 3.5 6 6\nv -0.5 6 6\nf 1 2 3\nf 1 3 4\n")
    toml = tmp_path / "ctx.toml"
    toml.write_text(
        f'[[data]]\nfile = "{data / "trk" / "nibabel_standard.trk"}"\nradius = 0.2\n\n'
        f'[[mesh]]\nfile = "{obj}"\ncolor = [0.8, 0.3, 0.2]\n\n'
        f'[volume]\nfile = "{data / "nifti" / "nibabel_standard.nii.gz"}"\ntf = "off"\n\n'
        '[[slice]]\nat = "k=3"\n\n'
        '[[clip]]\nshape = "plane:0,0,11:0,0,1"\n\n'
        '[camera]\nview = [0.3, 1, -0.2]\n\n[render]\nsize = [96, 72]\n'
    )
    scene = gtubes.Scene(gtubes.load(toml))
    cam = scene.camera(SIZE)
    outs = {k: tmp_path / f"{k}.npy" for k in ("depth", "normal", "albedo")}
    cli("render", toml, "-o", tmp_path / "x.npy", *[a for k, p in outs.items() for a in (f"--{k}", p)])
    depth = scene.depth(cam, SIZE)
    assert np.array_equal(depth, np.load(outs["depth"]))
    assert np.array_equal(scene.normal(cam, SIZE), np.load(outs["normal"]))
    assert np.array_equal(scene.albedo(cam, SIZE), np.load(outs["albedo"]))
    assert np.array_equal(scene.render(cam, SIZE)[..., :3], np.load(tmp_path / "x.npy"))
    # The mesh and the slice are in the picture: the mesh's colour and the slice's grey levels.
    alb = scene.albedo(cam, SIZE)
    assert (np.abs(alb - [0.8, 0.3, 0.2]).max(-1) < 0.01).sum() > 20
    assert np.isfinite(depth).mean() > 0.1
