"""Model input writers (gravelbed.model_inputs): every format parses back with a minimal reader written
here, the numbers in it are the input's (thicknesses, fractions summing to 1, class diameters) and the
porosity of each layer is the chosen predictor's value computed independently in this file."""

import csv
import dataclasses
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gravelbed import coupling as MI
from gravelbed.cli import app
from gravelbed.coupling.safe_text import layer_text, one_line
from gravelbed.grains import predictors as P

EDGES = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]
LAYERS = {  # name: (thickness m, mass fractions), top first
    "armour": (0.10, [0.02, 0.05, 0.13, 0.30, 0.35, 0.15]),
    "subsurface": (0.30, [0.10, 0.15, 0.20, 0.25, 0.20, 0.10]),
    "substrate": (0.60, [0.15, 0.20, 0.25, 0.20, 0.15, 0.05]),
}
RHO = 2650.0


def write_csv(path, layers=LAYERS, edges=EDGES):
    head = ["layer", "thickness_m"] + [f"{a:g}-{b:g}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    rows = [",".join(head)] + [f"{n},{t}," + ",".join(map(str, f)) for n, (t, f) in layers.items()]
    path.write_text("# test bed, top layer first\n" + "\n".join(rows) + "\n")
    return path


@pytest.fixture
def layers_csv(tmp_path):
    return write_csv(tmp_path / "layers.csv")


@pytest.fixture
def uniform_csv(tmp_path):
    f = LAYERS["subsurface"][1]
    return write_csv(tmp_path / "uniform.csv", {"upper": (0.2, f), "lower": (0.2, f)})


# ---- independent grain-size statistics (log-linear cumulative curve, φ moments) -----------------------


def d_percent(frac, p, edges=EDGES):
    cum = np.concatenate([[0.0], np.cumsum(frac)])
    q = p / 100.0
    j = int(np.searchsorted(cum, q)) - 1  # class j holds the crossing
    t = (q - cum[j]) / (cum[j + 1] - cum[j])
    return math.exp(math.log(edges[j]) + t * math.log(edges[j + 1] / edges[j]))


def fraction_finer(frac, size, edges=EDGES):
    cum = np.concatenate([[0.0], np.cumsum(frac)])
    return float(np.interp(math.log(size), np.log(edges), cum))


def sigma_phi(frac, edges=EDGES):
    e = np.asarray(edges)
    phi = -np.log2(np.sqrt(e[:-1] * e[1:]))
    f = np.asarray(frac)
    m = f @ phi
    return math.sqrt(f @ (phi - m) ** 2)


def expected(method, frac):
    if method == "komura":
        return 0.245 + 0.0864 / (0.1 * d_percent(frac, 50)) ** 0.21  # Komura (1963), D50 in mm
    if method == "wu-wang":
        return 0.13 + 0.21 / (d_percent(frac, 50) + 0.002) ** 0.21  # Wu & Wang (2006)
    if method == "wooster":
        return 0.42 * (2.0 ** sigma_phi(frac)) ** -0.458  # Wooster et al. (2008), σg form (SCHISM, MUSTANG)
    if method == "wooster-phi":
        return 0.621 * math.exp(-0.457 * sigma_phi(frac))  # Wooster et al. (2008), σφ form
    if method == "frings":
        return 0.353 - 0.068 * sigma_phi(frac) + 0.146 * fraction_finer(frac, 5.0)
    if method == "lpm":
        e = np.asarray(EDGES)
        return float(P.lpm_porosity(frac, np.sqrt(e[:-1] * e[1:]), 0.36)[0])
    raise AssertionError(method)


# ---- minimal readers of each format ------------------------------------------------------------------


def read_cas(text):
    """TELEMAC steering lines: 'KEY = v;v;...' with continuation lines, '/' comments."""
    out, key = {}, None
    for line in text.splitlines():
        if line.startswith("/") or not line.strip():
            continue
        if "=" in line:
            key, val = (s.strip() for s in line.split("=", 1))
            out[key] = val
        else:
            out[key] += line.strip()
    return {k: v.split(";") for k, v in out.items()}


def read_ini_sections(text):
    """Delft3D INI: ordered list of (section, {key: value}); '#' or '*' starts a comment line."""
    secs = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line[0] in "#*":
            continue
        if line.startswith("["):
            secs.append((line[1 : line.index("]")].lower(), {}))
        else:
            k, v = (s.strip() for s in line.split("=", 1))
            secs[-1][1][k.lower()] = v
    return secs


def read_namelists(text):
    """Fortran namelists &group ... / (text outside ignored, '!' comments): {group: {key: [values]}}."""
    groups, cur = {}, None
    for raw in text.splitlines():
        line = raw.split("!")[0].strip()
        if cur is None:
            if line.startswith("&"):
                cur = line[1:].strip().lower()
                groups[cur] = {}
            continue
        if line == "/":
            cur = None
            continue
        if line:
            k, v = (s.strip() for s in line.split("=", 1))
            groups[cur][k.lower()] = [x.strip().strip("'") for x in v.split(",")]
    return groups


def num(s):
    return float(s.lower().replace("d", "e"))


def read_table(text):
    return list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))


# ---- tests ------------------------------------------------------------------------------------------


def test_csv_and_toml_read_the_same_bed(layers_csv, tmp_path):
    toml = tmp_path / "layers.toml"
    body = f"class_edges_mm = {EDGES}\n" + "".join(
        f'[[layers]]\nname = "{n}"\nthickness_m = {t}\nfractions = {f}\n' for n, (t, f) in LAYERS.items()
    )
    toml.write_text(body)
    a, b = MI.read_layers(layers_csv), MI.read_layers(toml)
    assert a.edges_mm == b.edges_mm == tuple(EDGES)
    np.testing.assert_allclose(a.fractions, b.fractions, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.thicknesses, [0.1, 0.3, 0.6])
    diam = tmp_path / "diam.csv"  # representative-diameter columns: d = log mid-points of the classes
    diam.write_text("layer,thickness_m,3,6\nonly,0.2,0.25,0.75\n")
    c = MI.read_layers(diam)
    np.testing.assert_allclose(c.diameters_mm, [3.0, 6.0], rtol=1e-12)


@pytest.mark.parametrize("method", ["komura", "wu-wang", "wooster", "wooster-phi", "frings", "lpm"])
def test_layer_porosity_is_the_predictor_value(layers_csv, method):
    bed = MI.read_layers(layers_csv)
    por = MI.layer_porosity(bed, method)
    want = [expected(method, f) for _, f in LAYERS.values()]
    np.testing.assert_allclose(por.values, want, rtol=1e-12)


def test_gaia(layers_csv, tmp_path):
    bed, por, written = MI.write_model_input(layers_csv, "gaia", tmp_path / "gaia.cas", "komura")
    assert [p.name for p in written] == ["gaia.cas", "gaia_user_bed_init.f"]
    text = written[0].read_text()
    assert text.isascii() and "gravelbed" in text and "komura" in text.lower() and "layers.csv" in text
    assert all(len(line) <= 71 for line in text.splitlines() if not line.startswith("/"))  # format72
    kv = read_cas(text)
    assert kv["NUMBER OF LAYERS FOR INITIAL STRATIFICATION"] == ["3"]
    np.testing.assert_allclose([float(x) for x in kv["LAYERS INITIAL THICKNESS"]], [0.1, 0.3, 0.6])
    n = [expected("komura", f) for _, f in LAYERS.values()]
    # several classes: NUMSTRAT + 1 values, the active layer first (lecdon_gaia.f)
    np.testing.assert_allclose(
        [float(x) for x in kv["LAYERS NON COHESIVE BED POROSITY"]], [n[0], *n], atol=1e-6
    )
    d = [float(x) for x in kv["CLASSES SEDIMENT DIAMETERS"]]
    e = np.asarray(EDGES)
    np.testing.assert_allclose(d, np.sqrt(e[:-1] * e[1:]) / 1000.0, rtol=1e-5)
    assert kv["CLASSES TYPE OF SEDIMENT"] == ["NCO"] * 6
    f0 = [float(x) for x in kv["CLASSES INITIAL FRACTION"]]
    assert abs(math.fsum(f0) - 1.0) < 1e-8  # GAIA stops if |Σ − 1| ≥ 1e-8
    np.testing.assert_allclose(f0, LAYERS["armour"][1], atol=1e-8)
    # USER_BED_INIT: every stratum's thickness and composition
    src = written[1].read_text()
    thick = {int(k): num(v) for k, v in re.findall(r"ESTRATUM\((\d),IPOIN\) = (\S+)", src)}
    assert thick == pytest.approx({1: 0.1, 2: 0.3, 3: 0.6})
    ratio = np.zeros((6, 3))
    for i, k, v in re.findall(r"RATIO_INIT\((\d),(\d),IPOIN\) = (\S+)", src):
        ratio[int(i) - 1, int(k) - 1] = num(v)
    np.testing.assert_allclose(ratio.T, [f for _, f in LAYERS.values()], atol=1e-8)
    np.testing.assert_allclose(ratio.sum(axis=0), 1.0, atol=1e-7)


# Every keyword the GAIA writer uses, with TYPE and DEFAUT1 as gaia.dico states them (openTELEMAC v8p4,
# tomsail/telemac-conda@5267f24, sources/gaia/gaia.dico; transcribed by hand, NOM1 = English name).
GAIA_DICO = {
    "CLASSES TYPE OF SEDIMENT": ("STRING", None),  # CO or NCO per class
    "CLASSES SEDIMENT DIAMETERS": ("REAL", ".01;.01"),
    "CLASSES SEDIMENT DENSITY": ("REAL", "2650.;2650."),
    "NUMBER OF LAYERS FOR INITIAL STRATIFICATION": ("INTEGER", "1"),
    "LAYERS INITIAL THICKNESS": ("REAL", None),
    "LAYERS NON COHESIVE BED POROSITY": ("REAL", "0.4;0.4"),
    "CLASSES INITIAL FRACTION": ("REAL", "1.;0."),
    "BED LOAD FOR ALL SANDS": ("LOGICAL", "NO"),  # NO: no non-cohesive class moves
    "ACTIVE LAYER THICKNESS": ("REAL", "10000."),  # ELAY0; 10000 m mixes every stratum in
    "FORTRAN FILE": ("STRING", "''"),
}


def _typed(kind, values):
    if kind == "REAL":
        return [float(v) for v in values]
    if kind == "INTEGER":
        return [int(v) for v in values]
    if kind == "LOGICAL":
        assert all(v in ("YES", "NO", "TRUE", "FALSE", "OUI", "NON") for v in values), values
        return values
    assert all(v.startswith("'") and v.endswith("'") or v in ("NCO", "CO") for v in values), values
    return values


def test_gaia_keywords_are_gaia_dico_keywords_with_its_types(layers_csv, tmp_path):
    _, _, written = MI.write_model_input(layers_csv, "gaia", tmp_path / "gaia.cas")
    kv = read_cas(written[0].read_text())
    assert set(kv) <= set(GAIA_DICO), set(kv) - set(GAIA_DICO)
    for key, values in kv.items():
        _typed(GAIA_DICO[key][0], values)
    # the keywords a layered non-cohesive case needs, not left at defaults that break it
    assert kv["BED LOAD FOR ALL SANDS"] == ["YES"]
    assert float(kv["ACTIVE LAYER THICKNESS"][0]) == pytest.approx(LAYERS["armour"][0])  # the top layer
    assert kv["FORTRAN FILE"] == ["'gaia_user_bed_init.f'"] and written[1].name == "gaia_user_bed_init.f"
    head = written[0].read_text()
    assert "10000 m" in head and "GAIA STEERING FILE" in head and "FORTRAN FILE" in head
    _, _, w2 = MI.write_model_input(layers_csv, "gaia", tmp_path / "g2.cas", active_layer_m=0.05)
    assert float(read_cas(w2[0].read_text())["ACTIVE LAYER THICKNESS"][0]) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="ACTIVE LAYER THICKNESS"):
        MI.write_model_input(layers_csv, "delft3d", tmp_path / "d.mor", active_layer_m=0.05)
    with pytest.raises(ValueError, match="must be > 0"):
        MI.write_model_input(layers_csv, "gaia", tmp_path / "g3.cas", active_layer_m=0.0)
    assert not (tmp_path / "d.mor").exists() and not (tmp_path / "g3.cas").exists()


FORTRAN_STUBS = """
module bief
end module bief
module declarations_special
  integer :: lu = 6
end module declarations_special
subroutine plante(i)
  integer, intent(in) :: i
  stop 1
end subroutine plante
program driver
  implicit none
  integer, parameter :: ns = 3, np = 2, nc = 6
  double precision :: e(ns, np), r(nc, ns, np)
  integer :: k, i
  e = -1d0
  r = -1d0
  call user_bed_init(ns, np, nc, e, r)
  do k = 1, ns
    write(*, '(ES25.16)') e(k, np), (r(i, k, np), i = 1, nc)
  end do
end program driver
"""


@pytest.mark.skipif(shutil.which("gfortran") is None, reason="gfortran not installed")
def test_gaia_user_bed_init_compiles_and_sets_every_stratum(layers_csv, tmp_path):
    _, _, written = MI.write_model_input(layers_csv, "gaia", tmp_path / "gaia.cas")
    (tmp_path / "stubs.f90").write_text(FORTRAN_STUBS)
    exe = tmp_path / "drv"
    cmd = ["gfortran", "-ffixed-line-length-72", "-Werror=line-truncation", "-o", str(exe),
           str(tmp_path / "stubs.f90"), str(written[1])]  # fmt: skip
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=10, check=True).stdout
    vals = np.array([float(v) for v in out.split()]).reshape(3, 7)
    np.testing.assert_allclose(vals[:, 0], [0.1, 0.3, 0.6], rtol=1e-12)
    np.testing.assert_allclose(vals[:, 1:], [f for _, f in LAYERS.values()], atol=1e-8)


NAMELIST_READERS = {
    "schism": """
program rd
  implicit none
  double precision :: Sd50(6), Srho(6), toplay_inithick = -1d0, porosity
  integer :: Nbed, sedlay_ini_opt, poro_option
  namelist /SED_CORE/ Sd50
  namelist /SED_OPT/ Srho, Nbed, sedlay_ini_opt, toplay_inithick, poro_option, porosity
  open(10, file='in.nml', status='old')
  read(10, nml=SED_CORE)
  read(10, nml=SED_OPT)
  write(*, '(8ES25.16)') Sd50, dble(Nbed), porosity
end program rd
""",
    "mustang": """
program rd
  implicit none
  logical :: l_unised
  double precision :: hseduni, cseduni, Awooster, Bwooster, poro_min = 0.2d0
  integer :: ksmiuni, ksmauni, poro_option
  character(len=20) :: name_var_n(6) = ''
  double precision :: diam_n(6) = 0d0, ros_n(6) = 0d0, cini_sed_n(6) = 0d0
  namelist /namsedim_init/ l_unised, hseduni, cseduni, ksmiuni, ksmauni
  namelist /namsedim_poro/ poro_option, Awooster, Bwooster, poro_min
  namelist /nmlgravels/ name_var_n, diam_n, ros_n, cini_sed_n
  open(10, file='in.nml', status='old')
  read(10, nml=namsedim_init)
  read(10, nml=namsedim_poro)
  read(10, nml=nmlgravels)
  write(*, '(5ES25.16)') hseduni, cseduni, dble(ksmauni), Awooster, sum(cini_sed_n)
end program rd
""",
}


@pytest.mark.skipif(shutil.which("gfortran") is None, reason="gfortran not installed")
@pytest.mark.parametrize("model", ["schism", "mustang"])
def test_namelists_read_by_fortran(model, tmp_path):
    f = [0.0, 0.0, 0.1, 0.2, 0.3, 0.4]  # all classes >= 2 mm: MUSTANG gravels only
    layers = write_csv(tmp_path / "l.csv", {"a": (0.25, f), "b": (0.25, f)})
    _, por, (path,) = MI.write_model_input(layers, model, tmp_path / "in.nml", "wooster")
    (tmp_path / "rd.f90").write_text(NAMELIST_READERS[model])
    r = subprocess.run(
        ["gfortran", "-o", "rd", "rd.f90"], cwd=tmp_path, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    out = subprocess.run(["./rd"], cwd=tmp_path, capture_output=True, text=True, timeout=10)
    assert out.returncode == 0, out.stderr
    v = [float(x) for x in out.stdout.split()]
    n = expected("wooster", f)
    if model == "schism":
        e = np.asarray(EDGES)
        np.testing.assert_allclose(v[:6], np.sqrt(e[:-1] * e[1:]), rtol=1e-5)
        assert v[6] == 2 and v[7] == pytest.approx(n, abs=1e-6)
    else:
        assert v[:3] == pytest.approx([0.5, RHO * (1 - n), 2], abs=1e-3)
        assert v[3] == pytest.approx(n, abs=1e-6) and v[4] == 1.0


def test_gaia_uniform_bed_needs_no_user_fortran(uniform_csv, tmp_path):
    _, _, written = MI.write_model_input(uniform_csv, "gaia", tmp_path / "g.cas")
    assert [p.name for p in written] == ["g.cas"]


def test_delft3d(layers_csv, tmp_path):
    bed, por, written = MI.write_model_input(layers_csv, "delft3d", tmp_path / "bed.mor", "wooster")
    mor, ini, sed = (p.read_text() for p in written)
    assert [p.name for p in written] == ["bed.mor", "bed_inicomp.ini", "bed.sed"]
    secs_mor = read_ini_sections(mor)
    assert [n for n, _ in secs_mor] == ["morphologyfileinformation", "morphology", "underlayer"]
    # rdmor reads the INI layout only when FileVersion is 02.00 (else it takes the old star format)
    assert secs_mor[0][1]["fileversion"] == "02.00" and float(secs_mor[1][1]["morfac"]) == 1.0
    ul = secs_mor[2][1]
    assert ul["iunderlyr"] == "2" and ul["ttlform"] == "1" and ul["iporosity"] == "0"
    assert float(ul["thtrlyr"]) == pytest.approx(0.1)
    assert ul["mxnulyr"] == "1"  # 3 layers = transport + 1 underlayer + base (allocmorlyr)
    assert float(ul["thunlyr"]) == pytest.approx(0.3)
    assert ul["inicomp"] == "bed_inicomp.ini"
    secs = read_ini_sections(ini)
    assert secs[0][0] == "bedcompositionfileinformation" and secs[0][1]["fileversion"] == "01.00"
    lays = [s for n, s in secs if n == "layer"]
    assert len(lays) == 3
    for lay, (t, f) in zip(lays, LAYERS.values(), strict=True):
        assert lay["type"] == "mass fraction"
        assert float(lay["thick"]) == pytest.approx(t)
        got = [float(lay[f"fraction{i}"]) for i in range(1, 7)]
        np.testing.assert_allclose(got, f, atol=1e-8)
        assert abs(sum(got) - 1) <= 1e-4  # rdinimorlyr's tolerance
    # the porosity table in the header: CDryB = RhoSol (1 − n) per layer
    cdryb = [float(x) for x in re.findall(r"CDryB = ([\d.]+) kg/m3", mor)]
    n = [expected("wooster", f) for _, f in LAYERS.values()]
    np.testing.assert_allclose(cdryb, [RHO * (1 - x) for x in n], atol=0.006)
    # the .sed: one [Sediment] block per class, named with its diameter, CDryB of the top layer
    ssecs = read_ini_sections(sed)
    assert ssecs[0] == ("sedimentfileinformation", ssecs[0][1]) and ssecs[0][1]["fileversion"] == "02.00"
    blocks = [b for n, b in ssecs if n == "sediment"]
    e = np.asarray(EDGES)
    d = np.sqrt(e[:-1] * e[1:])
    assert [b["name"] for b in blocks] == [f"#S{i + 1}_{x:.3g}mm#" for i, x in enumerate(d)]
    np.testing.assert_allclose([float(b["seddia"]) for b in blocks], d / 1000, rtol=1e-5)
    assert [b["sedtyp"] for b in blocks] == ["sand"] + ["bedload"] * 5  # 1-2 mm sand, gravel bedload
    np.testing.assert_allclose([float(b["cdryb"]) for b in blocks], RHO * (1 - n[0]), atol=1e-3)
    assert all(float(b["rhosol"]) == RHO and float(b["inisedthick"]) == pytest.approx(1.0) for b in blocks)
    # every FractionN of the IniComp file labelled with its class and diameter
    assert "# Fraction4 = S4_11.3mm: 8-16 mm, D = 11.31 mm" in ini


def test_schism(uniform_csv, tmp_path):
    _, por, (path,) = MI.write_model_input(uniform_csv, "schism", tmp_path / "sediment.nml", "komura")
    g = read_namelists(path.read_text())
    e = np.asarray(EDGES)
    np.testing.assert_allclose([num(x) for x in g["sed_core"]["sd50"]], np.sqrt(e[:-1] * e[1:]), rtol=1e-5)
    opt = g["sed_opt"]
    assert opt["nbed"] == ["2"] and opt["sedlay_ini_opt"] == ["0"] and opt["poro_option"] == ["1"]
    assert num(opt["porosity"][0]) == pytest.approx(expected("komura", LAYERS["subsurface"][1]), abs=1e-6)
    assert [num(x) for x in opt["srho"]] == [RHO] * 6


def test_schism_top_layer_thickness_and_its_own_wooster(tmp_path):
    f = LAYERS["armour"][1]
    p = write_csv(tmp_path / "b.csv", {"top": (0.05, f), "mid": (0.3, f), "low": (0.3, f)})
    _, _, (path,) = MI.write_model_input(p, "schism", tmp_path / "s.nml")
    opt = read_namelists(path.read_text())["sed_opt"]
    assert opt["sedlay_ini_opt"] == ["1"] and num(opt["toplay_inithick"][0]) == pytest.approx(0.05)
    # SCHISM's poro_option = 2 (sed_poro.F90) is Wooster's geometric form with σg = 2^σψ, σψ = σφ
    e = np.asarray(EDGES)
    sg = 2.0 ** sigma_phi(f)
    assert 1 < sg < 4
    assert MI.schism_wooster_porosity(np.sqrt(e[:-1] * e[1:]), f) == pytest.approx(
        0.42 * sg**-0.458, rel=1e-12
    )


def test_mustang(uniform_csv, tmp_path):
    _, por, (path,) = MI.write_model_input(uniform_csv, "mustang", tmp_path / "para.txt", "frings")
    g = read_namelists(path.read_text())
    n = expected("frings", LAYERS["subsurface"][1])
    init = g["namsedim_init"]
    assert init["l_unised"] == [".true."] and init["ksmiuni"] == ["1"] and init["ksmauni"] == ["2"]
    assert num(init["hseduni"][0]) == pytest.approx(0.4)
    assert num(init["cseduni"][0]) == pytest.approx(RHO * (1 - n), abs=1e-3)
    assert num(g["namsedim_poro"]["awooster"][0]) == pytest.approx(n, abs=1e-6)
    grav, sand = g["nmlgravels"], g["nmlsands"]
    keys = lambda grp, k: [num(v[0]) for kk, v in grp.items() if kk.startswith(k)]  # noqa: E731
    diam = keys(grav, "diam_n") + keys(sand, "diam_n")
    assert diam == sorted(diam, reverse=True)  # coarsest first
    assert min(keys(grav, "diam_n")) >= 0.002 > max(keys(sand, "diam_n"))
    cini = keys(grav, "cini_sed_n") + keys(sand, "cini_sed_n")
    np.testing.assert_allclose(sorted(cini), sorted(LAYERS["subsurface"][1]), atol=1e-6)
    # MUSTANG stops unless the sum is exactly 1 (MUSTANG_sedinit), in single or double precision
    assert sum(cini) == 1.0 and np.float32(0) + np.cumsum(np.float32(cini))[-1] == np.float32(1.0)


def test_hecras(layers_csv, tmp_path):
    _, por, (path,) = MI.write_model_input(layers_csv, "hecras", tmp_path / "classes.csv", "lpm")
    rows = read_table(path.read_text())
    assert len(rows) == 20  # HEC-RAS has twenty grain classes, 0.002-2048 mm on the psi scale
    assert [r["name"] for r in rows][:3] == ["Clay", "Very Fine Silt", "Fine Silt"]
    assert rows[12]["name"] == "Medium Gravel" and rows[19]["name"] == "Large Boulders"
    lower = [float(r["d_lower_mm"]) for r in rows]
    assert lower[0] == 0.002 and lower[5] == 0.0625 and lower[10:] == [2.0**k for k in range(1, 11)]
    first = lower.index(EDGES[0])  # the input's 1-64 mm classes are HEC-RAS classes 10-15
    for name, (_, f) in LAYERS.items():
        pct = [float(r[f"{name}_percent"]) for r in rows]
        assert math.fsum(pct) == pytest.approx(100.0, abs=1e-5)
        np.testing.assert_allclose(pct[first : first + 6], np.multiply(f, 100), atol=1e-6)
        assert not any(pct[:first]) and not any(pct[first + 6 :])
        assert float(rows[-1][f"{name}_percent_finer"]) == pytest.approx(100.0)
        n_cls = np.array([float(r[f"{name}_porosity"]) for r in rows])
        # Colby (1963) mixing of the class porosities returns the layer's porosity
        n_mix = 1 - 1 / float(np.sum(np.asarray(pct) / 100 / (1 - n_cls)))
        assert n_mix == pytest.approx(expected("lpm", f), abs=1e-6)
    assert "no interpolation" in path.read_text()


def test_hecras_classes_off_its_edges_are_split_log_linearly(tmp_path):
    csv_path = tmp_path / "odd.csv"
    csv_path.write_text("layer,thickness_m,0.063-3,3-12\nbed,0.5,0.4,0.6\n")
    _, _, (path,) = MI.write_model_input(csv_path, "hecras", tmp_path / "h.csv")
    rows = {r["name"]: float(r["bed_percent"]) for r in read_table(path.read_text())}
    # 0.063 mm snaps to HEC-RAS's 0.0625; 3 mm is no HEC-RAS edge: 0.0625-3 mm holds 40 %, split in log D
    assert rows["Very Fine Gravel"] == pytest.approx(
        40 * math.log(3 / 2) / math.log(3 / 0.0625) + 60 * math.log(4 / 3) / math.log(4), rel=1e-6
    )
    assert rows["Medium Gravel"] == pytest.approx(60 * math.log(12 / 8) / math.log(4), rel=1e-6)
    assert "split" in path.read_text()
    bad = tmp_path / "big.csv"
    bad.write_text("layer,thickness_m,1000-4000\nbed,0.5,1\n")
    with pytest.raises(ValueError, match="outside HEC-RAS's 0.002-2048 mm"):
        MI.write_model_input(bad, "hecras", tmp_path / "b.csv")


def _toy_model(path, inner_edges):
    """A one-member surrogate model file with fixed weights (features: location + 3 fractions)."""
    feats = ["location", "f1", "f2", "f3"]
    doc = {
        "format": "gravelbed-fnn",
        "format_version": 1,
        "input_schema": {"features": feats, "fraction_features": feats[1:], "class_edges_mm": inner_edges},
        "scaler": {"mean": [0.05, 0.3, 0.4, 0.3], "scale": [0.02, 0.2, 0.2, 0.2]},
        "target": {"mean": 0.3, "scale": 0.05},
        "members": [{"W1": [[0.1, -0.2], [0.5, 0.3], [-0.4, 0.2], [0.3, -0.6]], "b1": [0.1, -0.1],
                     "W2": [0.8, -0.5], "b2": 0.05}],
        "training_range": {"min": [0.0, 0.0, 0.0, 0.0], "max": [1.0, 1.0, 1.0, 0.75]},
    }  # fmt: skip
    path.write_text(json.dumps(doc))
    return doc


def test_surrogate_porosity_on_the_model_classes(layers_csv, tmp_path):
    model = tmp_path / "m.json"
    doc = _toy_model(model, [2.0, 8.0])
    bed = MI.read_layers(layers_csv)
    por = MI.layer_porosity(bed, str(model), location=0.05)
    for n, (_, f) in zip(por.values, LAYERS.values(), strict=True):
        fine, mid = fraction_finer(f, 2.0), fraction_finer(f, 8.0) - fraction_finer(f, 2.0)
        x = np.array([0.05, fine, mid, 1 - fine - mid])
        z = (x - np.array(doc["scaler"]["mean"])) / np.array(doc["scaler"]["scale"])
        m = doc["members"][0]
        h = 1 / (1 + np.exp(-(z @ np.array(m["W1"]) + m["b1"])))
        # float64 by hand against the default f32 evaluator (within 1e-6: tests/test_fast_evaluator.py)
        assert n == pytest.approx((h @ m["W2"] + m["b2"]) * 0.05 + 0.3, rel=0, abs=1e-6)
    # the armour's coarse fraction (0.80 above 8 mm) exceeds the training maximum 0.75 of f3
    assert por.flags == ("outside the surrogate's training range", "", "")
    # no location: the middle of the training range (0 … 1 here), as gravelbed porosity and predict use
    assert (
        MI.layer_porosity(bed, str(model)).values == MI.layer_porosity(bed, str(model), location=0.5).values
    )


def test_predictor_validity_is_flagged(tmp_path):
    fine = write_csv(
        tmp_path / "fine.csv", {"sand": (0.1, [0.9, 0.1, 0, 0, 0, 0])}, edges=[0.01, 0.02, 1, 2, 4, 8, 16]
    )
    por = MI.layer_porosity(MI.read_layers(fine), "komura")  # D50 ≈ 0.018 mm < 0.0625 mm
    assert por.flags == ("outside the predictor's validity range",)


@pytest.mark.parametrize(
    ("layers", "match"),
    [
        ({"a": (-0.1, [0.5, 0.5, 0, 0, 0, 0])}, r"layers\[a\]\.thickness_m = -0.1: must be > 0"),
        ({"a": (0.1, [0.5, 0.4, 0, 0, 0, 0])}, r"layers\[a\]\.fractions sum to 0\.9"),
        ({"a": (0.1, [1.2, -0.2, 0, 0, 0, 0])}, r"layers\[a\]\.fractions: each must be a mass fraction"),
    ],
)
def test_bad_layers_name_the_field(tmp_path, layers, match):
    with pytest.raises(ValueError, match=match):
        MI.read_layers(write_csv(tmp_path / "bad.csv", layers))


def test_bad_choices_name_the_field(layers_csv, tmp_path):
    with pytest.raises(ValueError, match="model = 'telemac2d': must be one of gaia, delft3d"):
        MI.write_model_input(layers_csv, "telemac2d", tmp_path / "x")
    with pytest.raises(ValueError, match="porosity_from = 'magic'"):
        MI.write_model_input(layers_csv, "gaia", tmp_path / "x", "magic")
    with pytest.raises(ValueError, match="model schism: every layer must have the same fractions"):
        MI.write_model_input(layers_csv, "schism", tmp_path / "x")
    with pytest.raises(ValueError, match="model mustang: every layer must have the same fractions"):
        MI.write_model_input(layers_csv, "mustang", tmp_path / "x")
    one = write_csv(tmp_path / "one.csv", {"a": (0.1, [1.0]), "b": (0.2, [1.0])}, edges=[2.0, 4.0])
    with pytest.raises(ValueError, match="single non-cohesive class"):
        MI.write_model_input(one, "gaia", tmp_path / "x")
    typo = tmp_path / "typo.toml"
    typo.write_text(
        'class_edges_mm = [2, 4, 8]\n[[layers]]\nname = "a"\nthicknes_m = 0.1\nfractions = [0.5, 0.5]\n'
    )
    with pytest.raises(ValueError, match=r"layers\.0\.thicknes_m: Extra inputs are not permitted"):
        MI.read_layers(typo)
    gap = tmp_path / "gap.csv"
    gap.write_text("layer,thickness_m,1-2,4-8\na,0.1,0.5,0.5\n")
    with pytest.raises(ValueError, match="does not start where the previous ends"):
        MI.read_layers(gap)
    assert not (tmp_path / "x").exists()


def test_cli(layers_csv, tmp_path):
    runner = CliRunner()
    out = tmp_path / "bed.mor"
    r = runner.invoke(app, ["model-input", str(layers_csv), "--model", "delft3d", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert out.exists() and (tmp_path / "bed_inicomp.ini").exists()
    assert "substrate" in r.output
    r = runner.invoke(app, ["model-input", str(layers_csv), "--model", "foo", "-o", str(out)])
    assert r.exit_code == 2 and "must be one of gaia" in r.output and "Traceback" not in r.output


# ---- layer names: checked when read, printed only through one sanitiser ------------------------------

FORTRAN_INJECTION = "x\n      call execute_command_line('touch /tmp/PWNED_F')\n!"
CAS_INJECTION = "/\nGRAIN DIAMETERS = 1e9"
HOSTILE = [
    FORTRAN_INJECTION,
    CAS_INJECTION,
    "a\r\n[Layer]\n   Thick = 99",  # Delft3D INI
    "a\n&namsedim_init\nl_unised = .false.\n/",  # a namelist group
    "*/ x /*",
    "a'b",
    'a"b',
    "a!b",
    "a#b#",
    "a,b",
    "a=b",
    "a&b",
    "a;b",
    "a\tb",
    "a\x1b[31mred",
    "a\u2028b",
    "a\x00b",
    "[bold]x[/bold]",
    "x" * 33,
    "",
]


def _hostile_csv(path, name):
    """The three-layer CSV of the examples with the top layer's name replaced by ``name`` (CSV-quoted)."""
    rows = [["layer", "thickness_m"] + [f"{a:g}-{b:g}" for a, b in zip(EDGES[:-1], EDGES[1:], strict=True)]]
    rows += [[n, str(t), *map(str, f)] for n, (t, f) in LAYERS.items()]
    rows[1][0] = name
    with open(path, "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerows(rows)
    return path


@pytest.mark.parametrize(
    ("model", "name", "siblings"),
    [
        ("gaia", FORTRAN_INJECTION, ["f_user_bed_init.f"]),
        ("gaia", CAS_INJECTION, ["f_user_bed_init.f"]),
        ("delft3d", "a\n[Layer]\n   Thick = 99", ["f_inicomp.ini", "f.sed"]),
        ("hecras", "a,b", []),
    ],
)
def test_cli_refuses_an_injected_layer_name_before_writing(tmp_path, model, name, siblings):
    layers = _hostile_csv(tmp_path / "hostile.csv", name)
    out = tmp_path / "f.cas"
    r = CliRunner().invoke(app, ["model-input", str(layers), "--model", model, "-o", str(out)])
    assert r.exit_code == 2, r.output
    msg = r.output.strip()
    assert "Traceback" not in msg and len(msg.splitlines()) == 1, msg  # one line
    assert str(layers) in msg and "layer row 1, column 'layer'" in msg
    assert "a layer name must be 1-32 characters: ASCII letters, digits" in msg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hostile.csv"]  # nothing written
    assert not any((tmp_path / s).exists() for s in siblings)


def test_cli_injection_leaves_the_name_escaped_and_cut_in_the_message(tmp_path):
    layers = _hostile_csv(tmp_path / "l.csv", FORTRAN_INJECTION)
    r = CliRunner().invoke(
        app, ["model-input", str(layers), "--model", "gaia", "-o", str(tmp_path / "f.cas")]
    )
    assert r.exit_code == 2
    assert '= "x\\n      call execute_command_line(\'touch"...: a layer name' in r.output  # repr, cut
    assert "\n      call" not in r.output and "PWNED" not in r.output


@pytest.mark.parametrize("name", HOSTILE)
def test_read_and_build_refuse_a_name_outside_the_pattern(tmp_path, name):
    with pytest.raises(ValueError, match=r"layer row 1, column 'layer' = .*: a layer name must be 1-32"):
        MI.read_layers(_hostile_csv(tmp_path / "l.csv", name))
    with pytest.raises(ValueError, match=r"layers\[0\]\.name = .*: a layer name must be"):
        MI.layered_bed([name], [0.1], [[0.5, 0.5]], edges_mm=[1, 2, 4])
    good = MI.layered_bed(["ok"], [0.1], [[0.5, 0.5]], edges_mm=[1, 2, 4])
    with pytest.raises(ValueError, match="a layer name must be"):
        MI.BedLayer(name, 0.1, good.layers[0].sample)
    with pytest.raises(ValueError, match="a layer name must be"):
        dataclasses.replace(good.layers[0], name=name)


def test_valid_names_pass_and_the_toml_name_is_checked(tmp_path):
    names = ["armour", "Layer 2", "sub-surface.v1", "_x", "A" * 32, "9"]
    bed = MI.layered_bed(names, [0.1] * 6, [[0.5, 0.5]] * 6, edges_mm=[1, 2, 4])
    assert [lay.name for lay in bed.layers] == names
    for outer in (" lead", "trail ", "a\n"):  # the CSV reader strips a cell; the name itself may not
        with pytest.raises(ValueError, match=r"layers\[0\]\.name = .*: a layer name must be"):
            MI.layered_bed([outer], [0.1], [[0.5, 0.5]], edges_mm=[1, 2, 4])
    assert MI.read_layers(_hostile_csv(tmp_path / "s.csv", " lead ")).layers[0].name == "lead"
    toml = tmp_path / "bad.toml"
    toml.write_text(
        'class_edges_mm = [2, 4]\n[[layers]]\nname = "a/b"\nthickness_m = 0.1\nfractions = [1.0]\n'
    )
    with pytest.raises(
        ValueError, match=rf"^{re.escape(str(toml))}: layers\[0\]\.name = 'a/b': a layer name"
    ):
        MI.read_layers(toml)


@pytest.mark.parametrize("name", HOSTILE)
def test_layer_text_leaves_no_line_break_quote_or_comment_sign(name):
    t = layer_text(name)
    assert t.isprintable() and t.isascii() and len(t) <= 32
    assert not any(c in t for c in "\n\r'\"!/*#=&$,;[]()\t")
    assert "*/" not in t and "/*" not in t
    assert len(layer_text(name + "\n" + name)) <= 32


def test_layer_text_and_one_line_keep_valid_text_unchanged():
    for name in ["armour", "Layer 2", "sub-surface.v1", "A" * 32]:
        assert layer_text(name) == name
    for line in [
        "input: /data/bed (v2).csv",
        "porosity: surrogate x.json — gravelbed.surrogate.load_model(x)",
    ]:
        assert one_line(line) == line
    assert one_line("a\nb\r\tc\u2028") == "a_b__c_"


def test_every_writer_prints_a_name_that_got_past_the_check_through_the_sanitiser(tmp_path):
    """Defence in depth: a bed whose name was changed after the check (here by force on the frozen
    dataclass) still gives files with no extra line and the name's breakout neutralised."""
    both = {
        "gaia": write_csv(tmp_path / "l.csv"),
        "delft3d": tmp_path / "l.csv",
        "hecras": tmp_path / "l.csv",
    }
    f = LAYERS["subsurface"][1]
    uni = write_csv(tmp_path / "u.csv", {"armour": (0.2, f), "lower": (0.2, f)})
    both |= {"schism": uni, "mustang": uni}
    for model, path in both.items():
        bed = MI.read_layers(path)
        por = MI.layer_porosity(bed, "komura")
        clean = MI.model_input_files(bed, por, model, "f.cas")
        for evil in (FORTRAN_INJECTION, CAS_INJECTION, "a\n&namsedim_init\n/", "x,y"):
            object.__setattr__(bed.layers[0], "name", evil)
            files = MI.model_input_files(bed, por, model, "f.cas")
            for role, text in files.items():
                assert len(text.splitlines()) == len(clean[role].splitlines()), (model, role, evil)
                assert "execute_command_line(" not in text
                for line, was in zip(text.splitlines(), clean[role].splitlines(), strict=True):
                    # only comment lines change (and HEC-RAS's column names), never a keyword line
                    assert line == was or line[:1] in "/!#:" or line.startswith("class,"), (model, line)
                for sign in "'\"!/#*=&$,;":  # no comment sign, quote or separator more than with 'armour'
                    assert text.count(sign) == clean[role].count(sign), (model, role, evil, sign)
                assert layer_text(evil) in text
            object.__setattr__(bed.layers[0], "name", "armour")


def test_a_layers_file_with_a_utf8_bom_is_read(layers_csv, tmp_path):
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + layers_csv.read_bytes().split(b"\n", 1)[1])  # BOM before the header
    a, b = MI.read_layers(layers_csv), MI.read_layers(bom)
    assert [lay.name for lay in b.layers] == list(LAYERS)
    np.testing.assert_array_equal(a.fractions, b.fractions)
    toml = tmp_path / "bom.toml"
    toml.write_bytes(
        b"\xef\xbb\xbfclass_edges_mm = [2, 4]\n[[layers]]\nname = 'a'\nthickness_m = 0.1\nfractions = [1.0]\n"
    )
    assert MI.read_layers(toml).layers[0].name == "a"
    r = CliRunner().invoke(app, ["model-input", str(bom), "--model", "gaia", "-o", str(tmp_path / "g.cas"),
                                 "--porosity-from", "komura"])  # fmt: skip
    assert r.exit_code == 0, r.output


def test_errors_of_a_layers_file_name_the_file(tmp_path):
    dup = write_csv(tmp_path / "dup.csv", {"a": (0.1, [1, 0, 0, 0, 0, 0]), "b": (0.1, [1, 0, 0, 0, 0, 0])})
    dup.write_text(dup.read_text().replace("\nb,", "\na,"))
    with pytest.raises(ValueError, match=rf"^{re.escape(str(dup))}: layer names must be unique"):
        MI.read_layers(dup)
    nan = write_csv(tmp_path / "nan.csv", {"armour": (float("nan"), [1, 0, 0, 0, 0, 0])})
    with pytest.raises(ValueError, match=rf"^{re.escape(str(nan))}: layers\[armour\]\.thickness_m = nan"):
        MI.read_layers(nan)
    r = CliRunner().invoke(app, ["model-input", str(nan), "--model", "gaia", "-o", str(tmp_path / "g.cas")])
    assert r.exit_code == 2 and str(nan) in r.output and "thickness_m = nan" in r.output
    assert not (tmp_path / "g.cas").exists()


_EXAMPLE_LAYERS = Path(__file__).resolve().parents[1] / "examples" / "layers" / "three_layer_bed.csv"


@pytest.mark.parametrize("name", ["we'ird.cas", 'a"b.cas', "two\nlines.cas", "bang!.cas", "sp ace.cas"])
def test_an_output_name_that_the_main_file_would_quote_is_refused(tmp_path, name):
    # GAIA's main file names the Fortran file (FORTRAN FILE = '<name>_user_bed_init.f'), Delft3D's the
    # composition file: a quote or newline in the output name would break out of those values
    out = tmp_path / name
    r = CliRunner().invoke(app, ["model-input", str(_EXAMPLE_LAYERS), "--model", "gaia", "-o", str(out)])
    err = r.stderr.strip()
    assert r.exit_code == 2 and "is not allowed here" in err and len(err.splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []
