"""Real lab files (gravelbed.io.samples): header normaliser, pan and total rows, title rows above the table,
several files, broken files; and the messy lab exports in examples/samples/.

Expected fractions come from the masses typed in examples/samples/make_lab_exports.py, not from the reader."""

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from openpyxl import Workbook
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.io.samples import classify_header, read_many, read_samples, read_table, samples_from_frame

EXAMPLES = Path(__file__).parents[1] / "examples" / "samples"
runner = CliRunner()
pytestmark = pytest.mark.filterwarnings("ignore::gravelbed.grains.sample.GrainSizeWarning")


@pytest.mark.parametrize(
    ("header", "role", "unit"),
    [
        ("Sieve size (mm)", "size", "mm"),
        ("Sieve size [mm]", "size", "mm"),
        ("Grain size (mm)", "size", "mm"),
        ("Sieve opening (mm)", "size", "mm"),
        ("Siebweite (mm)", "size", "mm"),
        ("Maschenweite [µm]", "size", "um"),
        ("aperture_um", "size", "um"),
        ("Size in mm", "size", "mm"),
        ("phi", "size", "phi"),
        ("Sieve (mm)", "size", "mm"),
        ("Mass retained (g)", "retained", "g"),
        ("Weight retained [kg]", "retained", "kg"),
        ("Rückstand [g]", "retained", "g"),
        ("% retained", "pct_retained", "%"),
        ("Cumulative % retained", "cum_retained", "%"),
        ("% passing", "finer", "%"),
        ("Percent finer", "finer", "%"),
        ("Durchgang [%]", "finer", "%"),
        ("D50 (mm)", "percentile", "mm"),
        ("d84", "percentile", None),
        ("Sample ID", "sample", None),
        ("lower_mm", "lower", "mm"),
        ("bar_head", "other", None),
        ("Sieve No.", "sieve_number", None),
        ("Mesh #", "sieve_number", None),
    ],
)
def test_header_normaliser(header, role, unit):
    h = classify_header(header)
    assert (h.role, h.unit) == (role, unit)


SIEVES = [16, 8, 4, 2, 1]
MASSES = [0, 120.0, 300.0, 180.0, 90.0]


def _frame(size_col, pan_label, total=None, value_col="Mass retained (g)"):
    sizes = [*SIEVES, pan_label]
    vals = [*MASSES, 10.0]
    if total is not None:
        sizes.append("Total")
        vals.append(total)
    return pd.DataFrame({size_col: sizes, value_col: vals}, dtype=object)


@pytest.mark.parametrize("pan", ["<1", "< 1 mm", "Receiver", "Bottom pan", "Pan (<1 mm)", "pan", 0])
def test_pan_rows_and_a_matching_total(pan):
    (s,) = samples_from_frame(
        _frame("Sieve size (mm)", pan, total=700.0), source="lab.csv", default_name="lab"
    )
    assert s.name == "lab"
    assert s.fraction_finer(1.0) == pytest.approx(10 / 700, rel=1e-12)  # the pan
    assert s.fraction_finer(4.0) - s.fraction_finer(2.0) == pytest.approx(180 / 700, rel=1e-12)


def test_total_row_mismatch_names_both_numbers():
    with pytest.raises(ValueError, match=r"lab\.csv.*total row says 720 g but the rows above sum to 700 g"):
        samples_from_frame(_frame("Sieve size (mm)", "Pan", total=720.0), source="lab.csv")
    # within 0.1 %: a rounded total is accepted
    samples_from_frame(_frame("Sieve size (mm)", "Pan", total=700.4), source="lab.csv")


def test_a_mass_without_a_size_is_an_error_not_dropped():
    df = _frame("Sieve size (mm)", "Pan")
    df.loc[2, "Sieve size (mm)"] = None
    with pytest.raises(ValueError, match="300 in row 3 has no sieve size"):
        samples_from_frame(df, source="lab.csv")


def _titled_workbook(path: Path, title_rows: int = 3) -> None:
    wb = Workbook()
    ws = wb.active
    ws.title = "Results"
    ws.append(["Particle size distribution - sieve analysis"])
    for i in range(title_rows - 1):
        ws.append([f"Project line {i}", "value"])
    ws.append(["Grain size (mm)", "Mass retained (g)"])
    for s, m in zip([*SIEVES, "Bottom pan"], [*MASSES, 10.0], strict=True):
        ws.append([s, m])
    ws.append([])
    ws.append(["Signed: A. Lab"])
    wb.save(path)


def test_xlsx_with_title_rows_header_detected_or_given(tmp_path):
    p = tmp_path / "BH-2.xlsx"
    _titled_workbook(p)
    (s,) = read_samples(p)
    assert s.name == "BH-2" and s.file == str(p)
    assert s.fraction_finer(1.0) == pytest.approx(10 / 700, rel=1e-12)
    assert read_table(p).attrs["header_row"] == 4
    (s2,) = read_samples(p, header_row=4, sheet="Results")
    (s3,) = read_samples(p, skip_rows=3, sheet=0)
    assert s2.fractions == s.fractions == s3.fractions
    with pytest.raises(ValueError, match="no size column"):
        read_samples(p, header_row=2)  # a title row is not a header
    with pytest.raises(ValueError, match=r"no sheet 'Other'.*\['Results'\]"):
        read_samples(p, sheet="Other")


def test_several_files_and_globs_keep_their_file_names(tmp_path):
    for n in ("a", "b"):
        _titled_workbook(tmp_path / f"{n}.xlsx")
    shutil.copy(EXAMPLES / "sieve_example.csv", tmp_path / "wide.csv")
    ss = read_many([tmp_path / "*.xlsx", tmp_path / "wide.csv"])
    assert [s.name for s in ss] == ["a", "b", "wide/bar_head", "wide/riffle", "wide/pool_tail"]
    assert [Path(s.file).name for s in ss] == ["a.xlsx", "b.xlsx", "wide.csv", "wide.csv", "wide.csv"]
    with pytest.raises(OSError, match=r"nomatch\*\.xlsx: no file matches"):
        read_many([tmp_path / "nomatch*.xlsx"])


def test_broken_files_one_clear_line_exit_2(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    renamed = tmp_path / "renamed.xlsx"
    renamed.write_text("size_mm,a\n1,2\n")
    zipped = tmp_path / "zipped.csv"
    _titled_workbook(zipped)
    cases = [(empty, "the file is empty"), (renamed, "not an XLSX workbook"), (zipped, "rename it .xlsx")]
    for path, msg in cases:
        with pytest.raises(ValueError, match=msg):
            read_samples(path)
        r = runner.invoke(app, ["porosity", str(path), "-o", str(tmp_path / "o.csv")])
        assert r.exit_code == 2, r.output
        assert str(path) in r.output and msg in r.output and "Traceback" not in r.output
        assert len(r.output.strip().splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()


def test_utf8_bom_and_windows_1252(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes("\ufeffSieve size (mm),Mass retained (g)\n4,0\n2,50\n1,50\nPan,0\n".encode())
    (s,) = read_samples(p)
    assert np.allclose(s.fractions, [0.5, 0.5]) and s.edges_mm == (1, 2, 4)
    q = tmp_path / "ansi.csv"
    q.write_bytes("Korngröße (mm);Rückstand (g)\n4;0\n2;50\n1;50\n".encode("cp1252"))
    (t,) = read_samples(q)
    assert t.fractions == s.fractions


def test_messy_lab_exports_in_examples():
    """examples/samples/lab_export.xlsx and lab_export_de.csv, made by make_lab_exports.py."""
    from importlib.util import module_from_spec, spec_from_file_location

    spec = spec_from_file_location("mk", EXAMPLES / "make_lab_exports.py")
    mk = module_from_spec(spec)
    spec.loader.exec_module(mk)
    (bh1,) = read_samples(EXAMPLES / "lab_export.xlsx")
    total = sum(mk.BH1) + mk.BH1_PAN
    assert bh1.name == "lab_export"
    assert bh1.fraction_finer(0.063) == pytest.approx(mk.BH1_PAN / total, rel=1e-12)
    assert bh1.fraction_finer(31.5) == pytest.approx(1 - mk.BH1[1] / total, rel=1e-12)
    assert any("derived column(s)" in n for n in bh1.notes)  # masses used, % columns not
    wide = read_samples(EXAMPLES / "lab_export.xlsx", sheet="Reach 3")
    assert [s.name for s in wide] == list(mk.WIDE)
    r2 = mk.WIDE["Riffle R-2"]
    assert wide[0].fraction_finer(63) == pytest.approx(1 - r2[0] / sum(r2), rel=1e-12)
    (de,) = read_samples(EXAMPLES / "lab_export_de.csv")
    assert de.fraction_finer(0.063) == pytest.approx(9.3 / 1912.9, rel=1e-9)


def test_cli_several_files_to_a_workbook(tmp_path):
    out = tmp_path / "out.xlsx"
    args = [
        "porosity",
        str(EXAMPLES / "lab_export.xlsx"),
        str(EXAMPLES / "lab_export_de.csv"),
        "-o",
        str(out),
    ]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    sheets = pd.read_excel(out, sheet_name=None)
    assert list(sheets) == ["porosity", "summary", "conductivity", "statistics", "notes", "settings"]
    por = sheets["porosity"]
    assert {"porosity (-)", "D50 (mm)", "σφ moments (φ)"} <= set(por.columns)
    assert set(por["sample"]) == {"lab_export", "lab_export_de"}
    assert "K (m/s)" in sheets["conductivity"].columns
    assert "recommended porosity (-)" in sheets["summary"].columns
    bad = tmp_path / "other" / "out.txt"
    r = runner.invoke(app, ["porosity", str(EXAMPLES / "lab_export_de.csv"), "-o", str(bad)])
    assert r.exit_code == 2 and "unknown output type '.txt'" in r.output and not bad.exists()
    assert not bad.with_suffix(".json").exists()


def test_every_sheet_of_a_workbook(tmp_path):
    """--sheet '*': one sample per sheet named after it; a cover sheet without a table is skipped."""
    p = tmp_path / "campaign.xlsx"
    _titled_workbook(p)
    from openpyxl import load_workbook

    wb = load_workbook(p)
    wb["Results"].title = "BH-1"
    cover = wb.create_sheet("Cover", 0)
    cover.append(["Sediment sampling campaign 2026"])
    cover.append(["Client", "River authority"])
    wb.copy_worksheet(wb["BH-1"]).title = "BH-2"
    wb.save(p)
    with pytest.warns(UserWarning, match="sheet 'Cover': no sample table, skipped"):
        ss = read_samples(p, sheet="*")
    assert [s.name for s in ss] == ["BH-1", "BH-2"] and ss[0].fractions == ss[1].fractions
    with pytest.raises(ValueError, match="for XLSX workbooks"):
        read_samples(EXAMPLES / "lab_export_de.csv", sheet="*")
    wide = read_samples(EXAMPLES / "lab_export.xlsx", sheet="*")
    assert [s.name for s in wide] == ["BH-1", "Riffle R-2", "Pool tail P-3"]


def test_stated_percent_passing_is_checked_against_the_masses():
    df = _frame("Sieve size (mm)", "Pan", total=700.0)
    # % passing as the masses give it (pan 10 g of 700 g); then one value mistyped
    passing = [100.0, 100 * 580 / 700, 100 * 280 / 700, 100 * 100 / 700, 100 * 10 / 700, None, None]
    (ok,) = samples_from_frame(df.assign(**{"% passing": passing}), source="lab.csv")
    assert not any("% passing" in n and "masses give" in n for n in ok.notes)
    passing[2] = 45.0  # 4 mm: the masses give 40 %
    with pytest.warns(UserWarning, match=r"says 45 % passing 4 mm but the masses give 40 %"):
        (bad,) = samples_from_frame(df.assign(**{"% passing": passing}), source="lab.csv")
    assert bad.fractions == ok.fractions  # the masses are what is read


def test_astm_sieve_numbers_beside_the_sizes_are_not_sizes():
    df = _frame("Sieve size (mm)", "Pan").assign(**{"Sieve No.": ["5/8 in", 2.5, 5, 10, 18, "Pan"]})
    df = df[["Sieve No.", "Sieve size (mm)", "Mass retained (g)"]]
    (s,) = samples_from_frame(df, source="us.csv")
    assert s.edges_mm[1:] == (1, 2, 4, 8, 16) and s.fraction_finer(1.0) == pytest.approx(10 / 700)
