"""Reading users' sample files (gravelbed.io.samples): layouts, units, autodetection and its errors.

Expected fractions are computed here by hand from the numbers typed in the example files
(tests/data/samples/*.csv), not by the reader."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gravelbed.grains.sample import GrainSizeWarning
from gravelbed.io.samples import read_samples, samples_from_frame

DATA = Path(__file__).parent / "data" / "samples"
APERTURES = [63, 31.5, 16, 8, 4, 2, 1, 0.5, 0.25, 0.125, 0.063]
BAR_HEAD = [0, 310, 820, 640, 380, 210, 120, 70, 40, 20, 10]  # g retained, pan 5 g


def test_sieve_wide_csv_with_pan():
    with pytest.warns(GrainSizeWarning) as rec:
        ss = read_samples(DATA / "sieve_wide.csv")
    assert sum("finer than 0.063 mm" in str(w.message) for w in rec) == 3  # a pan in every sample
    assert [s.name for s in ss] == ["bar_head", "riffle", "pool_tail"]
    s = ss[0]
    assert s.source == "sieve"
    total = sum(BAR_HEAD) + 5
    # mass on the 31.5 mm sieve = the class 31.5–63 mm; the pan = the class below 0.063 mm
    assert s.fraction_finer(63) - s.fraction_finer(31.5) == pytest.approx(310 / total, rel=1e-12)
    assert s.fraction_finer(0.063) == pytest.approx(5 / total, rel=1e-12)
    assert s.fraction_finer(2.0) == pytest.approx((120 + 70 + 40 + 20 + 10 + 5) / total, rel=1e-12)
    riffle = ss[1]  # 120 g on the 63 mm sieve: a class above it, one sieve step (63 × 63/31.5 mm)
    assert riffle.edges_mm[-1] == pytest.approx(126.0)
    assert any("coarser than 63 mm" in n for n in riffle.notes)


def test_finer_long_csv_reproduces_parker():
    with pytest.warns(GrainSizeWarning):
        ss = read_samples(DATA / "finer_long.csv")
    parker = {s.name: s for s in ss}["parker"]
    assert parker.percentile(50) == pytest.approx(0.28583147875448067, rel=1e-12)
    gravel = {s.name: s for s in ss}["gravel"]
    assert gravel.fraction_finer(16) == pytest.approx(0.61, rel=1e-12)
    assert gravel.edges_mm[0] == 0.25 and gravel.edges_mm[-1] == 64  # 0 % and 100 % points kept
    assert gravel.percentile(50) == pytest.approx(8 * 2 ** ((0.50 - 0.38) / (0.61 - 0.38)), rel=1e-12)


def test_classes_wide_fractions_and_percentages():
    ss = read_samples(DATA / "classes_wide.csv")
    b, sp = ss
    assert b.edges_mm == (0.5, 1, 2, 4, 8, 16, 32)
    assert np.allclose(b.fractions, [0.2, 0, 0, 0, 0.8, 0])
    assert np.allclose(sp.fractions, [0.05, 0.10, 0.20, 0.30, 0.25, 0.10])  # percent -> fraction


def test_percentile_table_fits_a_log_normal_through_the_given_d50():
    with pytest.warns(GrainSizeWarning, match="largest misfit") as rec:
        ss = read_samples(DATA / "percentiles.csv")
    c = ss[0]
    assert c.name == "coarse" and c.source == "percentiles (log-normal fit)"
    assert c.percentile(50) == pytest.approx(14.0, rel=1e-12)  # the given D50 is kept
    from scipy.special import ndtri

    # σ by least squares through ln D50 with z16 = −z84: σ = (ln D84 − ln D16) / (2 z84)
    s_ln = (math.log(38.0) - math.log(4.2)) / (2 * ndtri(0.84))
    assert c.moments()["geometric"]["sigma_g"] == pytest.approx(math.exp(s_ln), rel=2e-3)
    # the misfit named in the note: D84 fitted = 14·e^(σ z84) = √(14² · 38/4.2), D16 = √(14² · 4.2/38); the
    # two misfits are equal in log terms (z16 = −z84), so rounding decides which one is named: either is right
    d84 = 14.0 * math.sqrt(38.0 / 4.2)
    d16 = 14.0 * math.sqrt(4.2 / 38.0)
    named84 = any(f"{d84:.4g} mm for the given 38 mm" in n for n in c.notes)
    named16 = any(f"{d16:.4g} mm for the given 4.2 mm" in n for n in c.notes)
    assert named84 or named16, c.notes
    rel = d84 / 38 - 1 if named84 else d16 / 4.2 - 1
    assert f"({100 * rel:+.2f} %)" in str(rec[0].message)


def test_percentiles_without_d50_are_fitted_by_least_squares():
    df = pd.DataFrame({"sample": ["s"], "D16 (mm)": [2.0], "D84 (mm)": [18.0]})
    (s,) = samples_from_frame(df)
    assert s.percentile(50) == pytest.approx(6.0, rel=1e-12)  # exact for two: √(2·18)
    assert s.notes == ()


def test_ambiguous_table_needs_a_layout():
    with pytest.raises(ValueError, match="--layout finer or --layout sieve"):
        read_samples(DATA / "ambiguous.csv")
    # a rising curve that stops short of 100 % is just as ambiguous; a peaked column is masses
    with pytest.raises(ValueError, match="--layout"):
        samples_from_frame(pd.DataFrame({"size": [1, 2, 4], "a": [5, 40, 90]}))
    with pytest.warns(GrainSizeWarning):  # 20 g on the top (4 mm) sieve: a class above it
        (peaked,) = samples_from_frame(pd.DataFrame({"size": [1, 2, 4], "a": [5, 40, 20]}))
    assert peaked.source == "sieve"
    with pytest.warns(GrainSizeWarning, match="10 % finer than 1 mm"):
        fin = read_samples(DATA / "ambiguous.csv", layout="finer")
    assert fin[0].fraction_finer(4) == pytest.approx(0.6)
    with pytest.warns(GrainSizeWarning):
        sv = read_samples(DATA / "ambiguous.csv", layout="sieve")
    assert sv[0].fraction_finer(4) - sv[0].fraction_finer(1) == pytest.approx(10 / 170)


def test_xlsx_in_micrometres_with_a_zero_pan(tmp_path):
    """G2Sd-style sheet: apertures in µm, the pan as size 0; same sample as the CSV."""
    df = pd.DataFrame({"Aperture (µm)": [a * 1000 for a in APERTURES] + [0], "bar_head": BAR_HEAD + [5]})
    p = tmp_path / "s.xlsx"
    df.to_excel(p, index=False, sheet_name="sieving")
    with pytest.warns(GrainSizeWarning):
        (x,) = read_samples(p, layout="sieve", sheet="sieving")
    with pytest.warns(GrainSizeWarning):
        c = read_samples(DATA / "sieve_wide.csv")[0]
    assert np.allclose(x.edges_mm, c.edges_mm, rtol=1e-12)
    assert np.allclose(x.fractions, c.fractions, rtol=1e-12)


def test_long_sieve_with_mass_column_and_phi_sizes():
    df = pd.DataFrame(
        {
            "sample": ["a"] * 4 + ["b"] * 4,
            "phi": [-3, -2, -1, 0] * 2,  # 8, 4, 2, 1 mm
            "mass_g": [0, 5, 10, 5, 0, 2, 2, 0],
        }
    )
    a, b = samples_from_frame(df)
    assert a.name == "a" and b.name == "b"
    # φ = 0 is the 1 mm sieve, not a pan; mass on a sieve lies between it and the next larger one
    assert np.allclose(a.edges_mm, [1, 2, 4, 8]) and np.allclose(a.fractions, [0.25, 0.5, 0.25])
    assert np.allclose(b.edges_mm, [2, 4, 8]) and np.allclose(b.fractions, [0.5, 0.5])


def test_representative_diameters_layout():
    df = pd.DataFrame({"diameter_mm": [1, 4, 16], "s": [20, 50, 30]})
    (s,) = samples_from_frame(df, layout="diameters")
    assert np.allclose(s.diameters_mm, [1, 4, 16]) and np.allclose(s.fractions, [0.2, 0.5, 0.3])


@pytest.mark.parametrize(
    ("frame", "layout", "match"),
    [
        ({"size_mm": [1, 2, 4], "a": [1, -2, 3]}, "sieve", r"sample 'a'.*must be ≥ 0"),
        ({"size_mm": [1, "x", 4], "a": [1, 2, 3]}, "sieve", "sizes must be numbers"),
        ({"lower_mm": [1, 3], "upper_mm": [2, 4], "a": [0.5, 0.5]}, "auto", "contiguous"),
        ({"lower_mm": [1, 2], "upper_mm": [2, 1.5], "a": [0.5, 0.5]}, "auto", "upper edge"),
        ({"size": [1, 2, 4], "a": [0, 50, 100], "A ": [0, 1, 1]}, "finer", "unique"),
        ({"foo": [1, 2], "bar": [3, 4]}, "auto", "no size column"),
        ({"sample": ["x"], "D50": [3.0], "D84": [2.0]}, "auto", r"sample 'x'.*increase with p"),
        ({"size": [1, 2], "a": [1, 2]}, "bogus", "layout = 'bogus'"),
    ],
)
def test_bad_tables_raise_clear_errors(frame, layout, match):
    df = pd.DataFrame(frame)
    if "A " in df.columns:  # a duplicate name after stripping blanks
        df = df.rename(columns={"A ": "a "})
    with pytest.raises(ValueError, match=match):
        samples_from_frame(df, layout=layout, source="t.csv")


def test_class_masses_are_normalised_with_a_warning():
    df = pd.DataFrame({"lower": [1, 2], "upper": [2, 4], "a": [30.0, 10.0]})
    with pytest.warns(GrainSizeWarning, match="taken as masses"):
        (s,) = samples_from_frame(df)
    assert np.allclose(s.fractions, [0.75, 0.25])


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(OSError, match="no such file"):
        read_samples(tmp_path / "none.csv")
    p = tmp_path / "x.json"
    p.write_text("{}")
    with pytest.raises(ValueError, match="unknown file type"):
        read_samples(p)


def test_a_folder_is_named_as_a_folder(tmp_path):
    with pytest.raises(OSError, match="is a folder, not a sample file"):
        read_samples(tmp_path)


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be"])
def test_utf16_csv_with_its_byte_order_mark_reads_as_the_utf8_one(tmp_path, encoding):
    # Excel's "Unicode text" export; utf-16-be has no mark of its own, so it is written with one
    text = "aperture_mm,retained_g\n4,0\n2,12.5\n1,25\n0.5,12.5\npan,0\n"
    p8, p16 = tmp_path / "a8.csv", tmp_path / "a16.csv"
    p8.write_text(text, encoding="utf-8")
    p16.write_bytes(("\ufeff" + text).encode(encoding))
    (a,), (b,) = read_samples(p8), read_samples(p16)
    assert np.array_equal(a.edges_mm, b.edges_mm) and np.array_equal(a.fractions, b.fractions)


def test_semicolon_csv_with_decimal_commas(tmp_path):
    p = tmp_path / "eu.csv"
    p.write_text("aperture_mm;retained_g\n4;0\n2;12,5\n1;25\n0,5;12,5\npan;0\n", encoding="utf-8")
    (s,) = read_samples(p)  # "retained" in a column name: the sieve layout
    assert np.allclose(s.edges_mm, [0.5, 1, 2, 4]) and np.allclose(s.fractions, [0.25, 0.5, 0.25])
