"""Figures (gravelbed.plots): every plot writes PNG and PDF; CLI commands."""

from __future__ import annotations

import numpy as np
import pytest

from gravelbed import plots
from gravelbed.analysis import sections
from gravelbed.analysis import synthetic as sy
from gravelbed.io import tables


@pytest.fixture(scope="module")
def bed():
    return sy.binary_packing(0.006, 0.0015, n_coarse=40, n_fine=300, box=((0, 0, 0), (0.025, 0.025, 0.02)))


@pytest.fixture(scope="module")
def profs(bed):
    z = sections.profile(bed, "z", planes=120, classify_by="both")
    x = sections.profile(bed, "x", planes=120)
    return z, x


def _ok(paths):
    for p in paths:
        assert p.exists() and p.stat().st_size > 1000


def test_profile_figures(profs, tmp_path):
    z, x = profs
    _ok(plots.save_figure(plots.plot_profile(z), tmp_path / "z.png", pdf=True))
    assert (tmp_path / "z.pdf").exists()
    _ok(plots.save_figure(plots.plot_profile([("a", z), ("b", z)], depth=True), tmp_path / "z2.pdf"))
    _ok(plots.save_figure(plots.plot_profile(x, ("porosity",)), tmp_path / "x.png"))
    with pytest.raises(ValueError, match="mix axes"):
        plots.plot_profile([("z", z), ("x", x)])


def test_gsd_and_classify_and_parity(bed, profs, tmp_path):
    z, _ = profs
    _ok(plots.save_figure(plots.plot_gsd_curves(z, planes=[10, 60, 110]), tmp_path / "g.png"))
    _ok(plots.save_figure(plots.plot_gsd_curves(z, classify_by="section"), tmp_path / "g2.png"))
    with pytest.raises(ValueError, match="planes"):
        plots.plot_gsd_curves(z, planes=[500])
    _ok(plots.save_figure(plots.plot_classify_by(bed, planes=80), tmp_path / "c.png"))
    y = z["porosity"].to_numpy()
    _ok(plots.save_figure(plots.plot_parity(y, y + 0.01 * np.sin(np.arange(len(y)))), tmp_path / "p.png"))
    with pytest.raises(ValueError, match="must end in"):
        plots.save_figure(plots.plot_parity(y, y), tmp_path / "p.txt")


def test_cli_plot(profs, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    z, _ = profs
    p = tmp_path / "z.parquet"
    tables.write_profile(z, p)
    r = CliRunner()
    res = r.invoke(app, ["plot", "profile", str(p), "-o", str(tmp_path / "f.png"), "--pdf"])
    assert res.exit_code == 0, res.output
    _ok([tmp_path / "f.png", tmp_path / "f.pdf"])
    res = r.invoke(app, ["plot", "gsd", str(p), "-o", str(tmp_path / "g.png"), "--planes", "1,50,100"])
    assert res.exit_code == 0, res.output
    res = r.invoke(app, ["plot", "profile", str(tmp_path / "nope.parquet"), "-o", str(tmp_path / "n.png")])
    assert res.exit_code == 2 and not (tmp_path / "n.png").exists()


def test_gsd_of_dataset_tables(profs, tmp_path):
    from gravelbed.learn import datasets

    z, _ = profs
    for c in (1, 2):
        df = datasets.dataset_frame(z, c, "run-x")  # f1..f9, or fine/coarse
        _ok(plots.save_figure(plots.plot_gsd_curves(df, n_curves=4), tmp_path / f"d{c}.png"))
