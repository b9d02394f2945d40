"""`gravelbed report`: one self-contained HTML page, checked as text and in a real headless browser
(Chromium through selenium; skipped where neither is installed - scripts/install installs both)."""

import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.workflows.report import build_report
from gravelbed.workflows.sample_porosity import read_and_predict

EXAMPLES = Path(__file__).parents[1] / "examples" / "samples"
runner = CliRunner()
FILES = [EXAMPLES / "lab_export.xlsx", EXAMPLES / "sieve_example.csv"]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report.html"
    r = runner.invoke(app, ["report", *map(str, FILES), "-o", str(out), "--title", "Reach 3 <survey>"])
    assert r.exit_code == 0, r.output
    assert f"wrote {out} (4 samples" in r.output
    return out


def test_page_is_self_contained_and_complete(page):
    text = page.read_text(encoding="utf-8")
    # nothing loaded from anywhere: no external src/href, no <link>, no script file, no @import
    assert not re.search(r"""(src|href)\s*=\s*['"](?!data:|#)""", text)
    assert "<link" not in text and "@import" not in text and "<script" not in text
    assert "Reach 3 &lt;survey&gt;" in text  # escaped
    assert text.count("data:image/png;base64,") == 2 * 4  # curves + porosity chart per sample
    for name in ("lab_export", "sieve_example/bar_head", "sieve_example/riffle", "sieve_example/pool_tail"):
        assert f">{name}<" in text
    assert "@media print" in text and "break-before: page" in text
    assert "Recommended porosity" in text and "Folk (1954) group" in text and "K (m/s)" in text
    assert "outside the plausible range" in text  # the riffle's LPM is flagged, with its message


def test_build_report_shows_the_surrogate_interval():
    smp, res, _ = read_and_predict([EXAMPLES / "lab_export_de.csv"])
    res[0]["summary"]["surrogate"] = {"porosity": 0.3, "lower": 0.25, "upper": 0.35, "in_domain": False}
    text = build_report(smp, res)
    assert "Surrogate: 0.300 [0.250 – 0.350]" in text and "outside</span> its training domain" in text


def test_report_refuses_other_extensions(tmp_path):
    r = runner.invoke(app, ["report", str(FILES[1]), "-o", str(tmp_path / "r.pdf")])
    assert r.exit_code == 2 and "name it .html" in r.output and not (tmp_path / "r.pdf").exists()


def _browser():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    driver = shutil.which("chromedriver")
    if not (chromium and driver):
        pytest.skip("no headless Chromium/chromedriver (scripts/install installs them)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(a)
    opts.binary_location = chromium
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=opts)


def test_page_renders_in_a_headless_browser(page, tmp_path):
    import base64

    drv = _browser()
    try:
        drv.set_window_size(1200, 900)
        drv.get(page.as_uri())
        assert drv.execute_script("return document.readyState") == "complete"
        assert drv.title == "Reach 3 <survey>"
        imgs = drv.execute_script(
            "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])"
        )
        assert len(imgs) == 8 and all(c and w > 0 and h > 0 for c, w, h in imgs), imgs
        # no request left the page: every resource it loaded is inline
        res = drv.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
        assert all(n.startswith("data:") for n in res), res
        severe = [e for e in drv.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
        assert not severe, severe
        # the print style sheet: each sample starts a page (4 samples + the overview)
        pdf = base64.b64decode(drv.execute_cdp_cmd("Page.printToPDF", {"printBackground": True})["data"])
        assert pdf.startswith(b"%PDF")
        assert len(re.findall(rb"/Type\s*/Page[^s]", pdf)) >= 5
    finally:
        drv.quit()


def test_report_with_a_surrogate_model(tmp_path):
    """A tiny surrogate (toy data of classification 2: location, fine, coarse): its value and interval
    appear in the summary and as an error bar row in the porosity table."""
    from gravelbed.learn.estimator import PorosityFNN
    from gravelbed.learn.toy import toy_dataset

    df, meta = toy_dataset(classification=2, n_runs=4, planes=30, seed=0)
    est = PorosityFNN(hidden=3, n_ensemble=2, random_state=0, max_iter=200)
    est.fit(df[meta["feature_columns"]], df["porosity"], fraction_features=["fine", "coarse"])
    model = tmp_path / "toy2.json"
    est.save(model, metadata={"class_edges_mm": [2.0], "classification": 2})
    out = tmp_path / "r.html"
    r = runner.invoke(app, ["report", str(FILES[1]), "-o", str(out), "--model", str(model)])
    assert r.exit_code == 0, r.output
    text = out.read_text(encoding="utf-8")
    assert text.count("Surrogate: ") == 3 and "surrogate (toy2.json)" in text
    assert re.search(r"Surrogate: 0\.\d{3} \[0\.\d{3} – 0\.\d{3}\]", text)
