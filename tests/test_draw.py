"""Drawings: a PNG and a GIF for every built-in mechanism and assembly mode; bad options rejected; new-mechanism."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text
from PIL import Image

from linkwear import InvalidInputError, Settings, builtin_names, evaluate, load_mechanism
from linkwear.cli import main
from linkwear.commands import draw as draw_command
from linkwear.errors import AssemblyError
from linkwear.mechanism import parse_mechanism
from linkwear.report import drawing
from linkwear.report.figures import save_figure
from linkwear.templates import template_names

DPI = 50
FRAMES = 5
OPTIMISED = "b=40.5 c=48.3 d=38.2 e=39.7 f=45.6 g=29.4 h=49.5 i=58.5 j=57.6 k=56.4".split()
CASES = [(name, mode) for name in builtin_names() for mode in load_mechanism(name).assemblies]


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def pixels(image) -> np.ndarray:
    """RGB values, shape (height, width, 3) uint8."""
    return np.asarray(image.convert("RGB"))


def near(rgb: np.ndarray, colour: str, tol: int = 40) -> int:
    """How many pixels are within ``tol`` (per channel) of a '#rrggbb' colour."""
    target = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return int(np.all(np.abs(rgb.astype(int) - target) <= tol, axis=-1).sum())


def assert_drawing(rgb: np.ndarray, mech):
    """Not blank: enough ink, many colours, the stance colour and every body's colour present."""
    ink = np.any(rgb < 235, axis=-1).mean()
    assert ink > 0.04, f"only {ink:.3f} of the pixels are drawn"
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 30
    assert near(rgb, drawing.STANCE_COLOUR) > 20, "the stance part of the foot path is missing"
    for body, colour in zip(mech.bodies, drawing.body_colours(mech), strict=True):
        assert near(rgb, colour, tol=25) > 3, f"body {body.name!r} ({colour}) is not visible"


def expected_size(figsize, dpi):
    return (round(figsize[0] * dpi), round(figsize[1] * dpi))


@pytest.mark.parametrize("name,mode", CASES)
def test_png_and_gif_for_every_builtin_and_mode(capsys, tmp_path, name, mode):
    png, gif = tmp_path / f"{name}-{mode}.png", tmp_path / f"{name}-{mode}.gif"
    code, out, err = run(
        capsys, "draw", name, "--assembly", mode, "--out", png, "--gif", gif, "--frames", FRAMES, "--dpi", DPI
    )
    assert code == 0, err
    assert str(png) in out and str(gif) in out
    with Image.open(png) as image:
        assert image.format == "PNG" and image.size == expected_size(drawing.FIGSIZE, DPI)
        assert_drawing(pixels(image), load_mechanism(name))
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.size == expected_size(drawing.FIGSIZE, DPI)
        assert image.n_frames == FRAMES
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append(pixels(image))
    assert np.any(np.any(frames[0] < 235, axis=-1)), "the first frame is blank"
    for k in range(1, FRAMES):
        assert np.any(np.any(frames[k] < 235, axis=-1))
        assert np.mean(np.any(frames[k] != frames[0], axis=-1)) > 0.002, f"frame {k} equals frame 0: nothing moves"


def test_default_output_name(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "draw", "--dpi", DPI)
    jansen = load_mechanism("jansen")
    assert code == 0, err
    assert (tmp_path / f"jansen-{jansen.default_assembly}.png").is_file()


def test_jansen_modes_look_different(tmp_path):
    images = {}
    for mode in ("strandbeest", "paper"):
        ev = evaluate("jansen", assembly=mode, settings=Settings(angles=drawing.DRAW_ANGLES))
        ax = drawing.draw_linkage(ev, labels=False)
        (path,) = save_figure(ax.figure, tmp_path / f"{mode}.png", dpi=DPI)
        images[mode] = pixels(Image.open(path))
    differ = np.mean(np.any(images["strandbeest"] != images["paper"], axis=-1))
    assert differ > 0.04, f"only {differ:.3f} of the pixels differ between the two modes"


def test_all_modes_side_by_side(capsys, tmp_path):
    out = tmp_path / "modes.png"
    code, _, err = run(capsys, "draw", "jansen", "--all-modes", "--out", out, "--dpi", DPI)
    assert code == 0, err
    n = len(load_mechanism("jansen").assemblies)
    size = (drawing.PANEL_SIZE[0] * n + drawing.LEGEND_WIDTH, drawing.PANEL_SIZE[1])
    with Image.open(out) as image:
        assert image.size == expected_size(size, DPI)
        rgb = pixels(image)
    half = rgb.shape[1] // 2
    assert near(rgb[:, :half], drawing.STANCE_COLOUR) > 20 and near(rgb[:, half:], drawing.STANCE_COLOUR) > 20


def test_angle_and_labels_change_the_picture(capsys, tmp_path):
    shots = {}
    for key, extra in {"0": [], "90": ["--angle", "90"], "bare": ["--no-labels"]}.items():
        path = tmp_path / f"{key}.png"
        assert run(capsys, "draw", "--out", path, "--dpi", DPI, *extra)[0] == 0
        shots[key] = pixels(Image.open(path))
    assert np.mean(np.any(shots["0"] != shots["90"], axis=-1)) > 0.01
    dark = {k: np.mean(np.all(v < 80, axis=-1)) for k, v in shots.items()}
    assert dark["bare"] < dark["0"], "--no-labels should remove the (black) point names"


def label_boxes(fig, dpi: int) -> list:
    """(text, display box) of every non-empty text in the figure's axes, drawn at ``dpi`` (the text alone,
    without a leader line)."""
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    return [
        (t.get_text(), Text.get_window_extent(t, renderer))
        for ax in fig.axes
        for t in ax.texts
        if t.get_text().strip() and t.get_visible()
    ]


def overlapping(boxes: list) -> list:
    return [
        (a, b)
        for n, (a, p) in enumerate(boxes)
        for b, q in boxes[n + 1 :]
        if p.x0 < q.x1 and q.x0 < p.x1 and p.y0 < q.y1 and q.y0 < p.y1
    ]


@pytest.mark.parametrize("name,mode", CASES)
def test_labels_never_overlap(name, mode):
    mech = load_mechanism(name)
    ev = evaluate(mech, assembly=mode, settings=Settings(angles=drawing.DRAW_ANGLES, method="dense"))
    links = drawing.bar_labels(mech)
    names = sorted(
        list(mech.points)
        + [links[frozenset(bar)] for body in mech.bodies for bar in body.bars if frozenset(bar) in links]
    )
    for angle in (0, 90, 200):
        ax = drawing.draw_linkage(ev, theta_index=drawing.angle_index(ev, angle))
        for dpi in (100, 40):
            boxes = label_boxes(ax.figure, dpi)
            assert sorted(text for text, _ in boxes) == names  # every point and named link, once
            assert overlapping(boxes) == [], f"{name} '{mode}' at {angle} deg, {dpi} dpi"


def test_labels_never_overlap_side_by_side():
    fig, _ = drawing.draw_modes_side_by_side("jansen", settings=Settings(angles=drawing.DRAW_ANGLES, method="dense"))
    boxes = label_boxes(fig, 100)
    assert len(boxes) == 2 * 19  # 13 points and 6 named links, in each of the two modes
    assert overlapping(boxes) == []


def test_place_labels_spreads_labels_that_want_one_place():
    fig = drawing.new_figure()
    ax = fig.add_subplot()
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.set_aspect("equal")
    requests = [
        {
            "text": f"label {n}",
            "xy": (50.0, 50.0),
            "direction": np.array([1.0, 0.0]),
            "gap_pt": 2.0,
            "clear_mm": 0.0,
            "style": {"fontsize": 9},
        }
        for n in range(12)
    ]
    artists = drawing.place_labels(ax, requests)
    assert len(artists) == 12
    boxes = label_boxes(fig, 100)
    assert len(boxes) == 12 and overlapping(boxes) == []
    assert artists[0].xyann[0] > 0 and abs(artists[0].xyann[1]) < 1e-9  # the first takes the place it asks for


def test_angle_index_and_frames():
    ev = evaluate("jansen", settings=Settings(angles=drawing.DRAW_ANGLES))
    assert drawing.angle_index(ev, 45) == 45 and drawing.angle_index(ev, -90) == 270
    assert drawing.angle_index(ev, 359.7) == 0 and drawing.angle_index(ev, 720.2) == 0
    idx = drawing.frame_indices(360, 72)
    assert idx.size == 72 and np.all(np.diff(idx) == 5)
    assert draw_command.DRAW_ANGLES == drawing.DRAW_ANGLES


def test_not_assembling_design_exits_1_naming_the_step(capsys, tmp_path):
    png = tmp_path / "bad.png"
    code, _, err = run(capsys, "draw", "--set", *OPTIMISED, "--out", png, "--gif", tmp_path / "bad.gif")
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "J5" in err and "deg" in err and "does not assemble" in err
    assert not png.exists() and not (tmp_path / "bad.gif").exists()


def test_not_assembling_mode_in_side_by_side_is_a_note(capsys, tmp_path):
    out = tmp_path / "modes.png"
    code, _, err = run(capsys, "draw", "--all-modes", "--set", *OPTIMISED, "--out", out, "--dpi", DPI)
    assert code == 1 and out.is_file()
    assert "'strandbeest'" in err and "J5" in err and "'paper'" not in err


def test_api_rejects_bad_arguments():
    ev = evaluate("jansen", settings=Settings(angles=60))
    with pytest.raises(InvalidInputError, match="theta_index"):
        drawing.draw_linkage(ev, theta_index=60)
    with pytest.raises(InvalidInputError, match="design"):
        drawing.draw_linkage(ev, design=1)
    with pytest.raises(InvalidInputError, match="frames"):
        drawing.render_frames(ev, frames=1)
    bad = evaluate("jansen", load_mechanism("jansen").lengths(dict(o.split("=") for o in OPTIMISED)))
    with pytest.raises(AssemblyError, match="J5"):
        drawing.draw_linkage(bad)


@pytest.mark.parametrize(
    "args,fragments",
    [
        (["--angle", "nan"], ["--angle", "nan"]),
        (["--angle", "inf"], ["--angle", "inf"]),
        (["--angle", "abc"], ["--angle", "abc"]),
        (["--frames", "1"], ["--frames", "1"]),
        (["--frames", "0"], ["--frames", "0"]),
        (["--frames", "361"], ["--frames", "361"]),
        (["--frames", "2.5"], ["--frames", "2.5"]),
        (["--fps", "0"], ["--fps", "0"]),
        (["--dpi", "5"], ["--dpi", "5"]),
        (["--dpi", "5000"], ["--dpi", "5000"]),
        (["--assembly", "upside"], ["assembly mode 'upside'"]),
        (["--assembly", "upside", "--all-modes"], ["assembly mode 'upside'"]),
        (["--set", "b=-3"], ["link 'b'", "-3"]),
        (["--out", "leg.jpg"], ["--out", "leg.jpg"]),
        (["--gif", "leg.png"], ["--gif", "leg.png"]),
        (["--gif", "leg.gif", "--all-modes"], ["--gif", "--all-modes"]),
        (["klonk"], ["Unknown mechanism 'klonk'"]),
    ],
)
def test_draw_rejects_bad_options(capsys, tmp_path, monkeypatch, args, fragments):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "draw", *args)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err
    assert not list(tmp_path.iterdir()), "nothing may be written on bad input"


# -------------------------------------------------------------------------------------------- new-mechanism
@pytest.mark.parametrize("template", template_names())
def test_new_mechanism_writes_a_file_that_loads_and_evaluates(capsys, tmp_path, template):
    path = tmp_path / "myleg.toml"
    code, out, err = run(capsys, "new-mechanism", "myleg", "--out", path, "--template", template)
    assert code == 0, err
    assert str(path) in out
    mech = load_mechanism(str(path))
    assert mech.name == "myleg"
    for mode in mech.assemblies:
        ev = evaluate(mech, assembly=mode, settings=Settings(angles=90))
        assert ev.assembles[0], mode
        assert ev.newton_euler_residual[0] < 1e-9
    assert run(capsys, "evaluate", path, "--angles", "90")[0] == 0


@pytest.mark.parametrize("name", template_names()[1:])
def test_new_mechanism_from_a_builtin_evaluates_like_the_builtin(name):
    text = draw_command.new_mechanism_text("copy", name)
    mine = parse_mechanism(text, path="copy.toml")
    assert mine.name == "copy"
    settings = Settings(angles=60)
    for mode in load_mechanism(name).assemblies:
        a = evaluate(mine, assembly=mode, settings=settings)
        b = evaluate(name, assembly=mode, settings=settings)
        assert np.array_equal(a.pos, b.pos, equal_nan=True)
        assert np.array_equal(a.wear_mean, b.wear_mean, equal_nan=True)


def test_new_mechanism_default_file_and_refusal_to_overwrite(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(capsys, "new-mechanism", "leg")[0] == 0
    path = tmp_path / "leg.toml"
    text = path.read_text()
    assert path.is_file() and "linkwear evaluate leg.toml" in text and "fourbar_leg" not in text
    path.write_text("# my edits\n")
    code, _, err = run(capsys, "new-mechanism", "leg")
    assert code == 2 and "--force" in err and "leg.toml" in err and err.count("\n") == 1
    assert path.read_text() == "# my edits\n", "an existing file must be left alone"
    assert run(capsys, "new-mechanism", "leg", "--force")[0] == 0
    assert load_mechanism(str(path)).name == "leg"


@pytest.mark.parametrize(
    "args,fragments",
    [
        (["new-mechanism", "1leg"], ["NAME", "'1leg'"]),
        (["new-mechanism", "my leg"], ["NAME", "'my leg'"]),
        (["new-mechanism", "leg", "--template", "klonk"], ["--template", "'klonk'"]),
        (["new-mechanism"], ["name"]),
    ],
)
def test_new_mechanism_rejects_bad_input(capsys, tmp_path, monkeypatch, args, fragments):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *args)
    assert code == 2 and err.count("\n") == 1
    for fragment in fragments:
        assert fragment in err, err
    assert not list(tmp_path.iterdir())


def test_new_mechanism_refuses_a_directory(capsys, tmp_path):
    (tmp_path / "leg.toml").mkdir()
    code, _, err = run(capsys, "new-mechanism", "leg", "--out", tmp_path / "leg.toml", "--force")
    assert code == 2 and "not a file" in err
