"""The coupling example (examples/coupling): export, build with gfortran, run a tiny two-layer bed.

Checks: the program's own fines-mass closure, and independently in Python from its CSV: fines conserved
to 1e-12, the porosity it used equals PortableModel.predict of the layer's fractions (1e-12, the
tolerance of tests/test_codegen.py), the layer thicknesses equal mass / (rho_s (1 - porosity)), the
porosity is constant before fines arrive and falls once they enter, the constant-porosity answer keeps
phi_0.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gravelbed.learn.portable import load_model

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "coupling"
RHO_S = 2650.0
TINY_NML = """&bed
  rho_s = 2650.0, thick_active = 0.05, thick_sub = 0.20, fine_active = 0.0, fine_sub = 0.0,
  q_f = 2.0e-4, t_on = 14400.0, t_off = 144000.0, k_ex = 5.0e-4,
  dt = 3600.0, nsteps = 48, nout = 4
/
"""

pytestmark = pytest.mark.skipif(
    shutil.which("gfortran") is None or shutil.which("gravelbed") is None,
    reason="needs gfortran (scripts/install) and the gravelbed command on PATH",
)


@pytest.fixture(scope="module")
def history(tmp_path_factory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("coupling")
    nml = out / "tiny.nml"
    nml.write_text(TINY_NML)
    r = subprocess.run(
        ["bash", str(EXAMPLE / "run.sh"), str(out), str(nml)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PLOT": "0"},
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "fines mass closure" in r.stdout
    return pd.read_csv(out / "history.csv", skipinitialspace=True)


def test_fines_mass_conserved(history):
    h = history
    supplied = 2.0e-4 * np.clip(np.minimum(h["t_s"], 144000.0) - 14400.0, 0.0, None)
    assert np.allclose(h["fines_expected"], supplied, rtol=1e-12, atol=1e-12)
    assert np.allclose(h["fines_mass"], supplied, rtol=1e-12, atol=1e-12)
    assert h["fines_mass"].iloc[-1] > 10.0  # fines really entered (kg/m2)


def test_porosity_is_the_surrogate_and_changes_when_fines_enter(history):
    h = history
    m = load_model(EXAMPLE / "model.json")
    m.precision = "f64"  # the example's generated code is double precision (f32: test_fast_evaluator.py)
    loc = 0.5 * (m.train_min[0] + m.train_max[0])  # the exported default location
    for layer in ("active", "sub"):
        f = h[f"fine_{layer}"].to_numpy()
        X = np.column_stack([np.full(f.size, loc), f, 1.0 - f])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            expected = m.predict(X)
        assert np.max(np.abs(h[f"poros_{layer}"] - expected)) < 1e-12
        thick = h[f"mass_{layer}"] / (RHO_S * (1.0 - h[f"poros_{layer}"]))
        assert np.allclose(h[f"thick_{layer}"], thick, rtol=1e-12)
        thick_const = h[f"mass_{layer}"] / (RHO_S * (1.0 - h[f"poros_{layer}"].iloc[0]))
        assert np.allclose(h[f"thick_{layer}_const"], thick_const, rtol=1e-12)
    before = h["t_s"] <= 14400.0
    assert h.loc[before, "poros_active"].nunique() == 1  # no fines yet: porosity unchanged
    assert h["poros_active"].iloc[-1] < h["poros_active"].iloc[0] - 0.01  # fines fill the voids
    assert h["fine_sub"].iloc[-1] > 0.0  # exchange reached the substrate
    assert np.allclose(h["bed_level"], h["thick_active"] + h["thick_sub"], rtol=1e-12)
    # with constant porosity every kg of fines adds volume; with the surrogate part of it fills voids
    assert h["bed_level"].iloc[-1] < h["bed_level_const"].iloc[-1]
