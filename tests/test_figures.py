"""The one way figures are saved: report.figures.save_figure (atomic, reproducible bytes, dpi rule, closes)."""

import matplotlib.pyplot as plt
import pytest
from PIL import Image

from linkwear.errors import InvalidInputError
from linkwear.report.figures import axes, new_figure, save_figure


def _figure():
    ax = axes(figsize=(2.0, 1.5))
    ax.plot([0, 1], [0, 1])
    return ax.figure


def test_formats_give_one_file_each_and_the_same_bytes_every_time(tmp_path):
    first = save_figure(_figure(), tmp_path / "a" / "fig", formats=("png", "pdf", "svg"), dpi=100)
    assert [p.name for p in first] == ["fig.png", "fig.pdf", "fig.svg"]
    again = save_figure(_figure(), tmp_path / "b" / "fig", formats=("png", "pdf", "svg"), dpi=100)
    same = [p.read_bytes() for p in first[:2]] == [p.read_bytes() for p in again[:2]]
    assert same, "PNG and PDF hold no timestamp or version (SVG ids are random unless svg.hashsalt is set)"
    with Image.open(first[0]) as image:
        assert image.size == (200, 150)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["fig.pdf", "fig.png", "fig.svg"]  # no temporary


def test_a_path_names_its_format_and_an_axes_saves_its_figure(tmp_path):
    fig = _figure()
    (path,) = save_figure(fig.axes[0], tmp_path / "x.pdf")
    assert path.read_bytes().startswith(b"%PDF")


def test_the_dpi_rule_is_one_line_naming_the_argument(tmp_path):
    for dpi, rule in ((99, 100), (0, 1), (150.0, 1), (True, 1)):
        with pytest.raises(InvalidInputError, match="'dpi' argument must be an integer") as info:
            save_figure(new_figure(), tmp_path / "x.png", dpi=dpi, min_dpi=rule)
        assert info.value.parameter == "dpi" and "\n" not in str(info.value)
    assert not (tmp_path / "x.png").exists()


def test_a_figure_that_pyplot_manages_is_released(tmp_path):
    fig, _ = plt.subplots()
    assert plt.fignum_exists(fig.number)
    save_figure(fig, tmp_path / "x.png", dpi=50)
    assert not plt.fignum_exists(fig.number)
