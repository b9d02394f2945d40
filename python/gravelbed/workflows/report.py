"""``gravelbed report SAMPLES -o report.html``: one self-contained HTML page for a run of samples.

Per sample: the cumulative (% finer) and frequency (% per φ) curves on a mm axis with the φ scale on top,
the GRADISTAT-level statistics (:func:`gravelbed.grains.statistics.gradistat`, Folk & Ward), the porosity
of every formula with its flags and the spread over the valid ones (a dot chart and a table), the
recommended value and its basis, the surrogate (by default the shipped sample-level model) with its
interval and its training-domain test, and the hydraulic conductivity. The figures are PNGs inlined as
base64 ``data:`` URIs and the style sheet is inline, so the page needs no network and no other file; a
print style sheet puts each sample on its own page (print to PDF from the browser).

Domain code only: :func:`build_report` returns the HTML text, :func:`write_report` writes it atomically;
the CLI (:mod:`gravelbed.cli.report`) prints.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import math
from typing import Any

__all__ = ["build_report", "write_report", "sample_figure", "porosity_figure"]

_CSS = """
:root { --ink: #1b1f24; --muted: #5b6470; --line: #d5dae0; --ok: #1f6fb2; --bad: #c0392b; --band: #e8f1fa; }
* { box-sizing: border-box; }
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, Helvetica, Arial, sans-serif;
       color: var(--ink); margin: 0 auto; max-width: 1100px; padding: 1.5rem; }
h1 { font-size: 1.6rem; margin: 0 0 .3rem; } h2 { font-size: 1.3rem; margin: 2rem 0 .4rem;
     border-bottom: 2px solid var(--line); padding-bottom: .2rem; }
h3 { font-size: 1.05rem; margin: 1.2rem 0 .3rem; }
.muted { color: var(--muted); } .small { font-size: .85rem; }
table { border-collapse: collapse; margin: .4rem 0 1rem; font-size: .9rem; }
th, td { border-bottom: 1px solid var(--line); padding: .25rem .6rem; text-align: left; vertical-align: top; }
th { background: #f4f6f8; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.flagged td { color: var(--bad); }
.summary { background: var(--band); border-left: 4px solid var(--ok); padding: .6rem .9rem; margin: .6rem 0; }
.grid { display: grid; grid-template-columns: repeat(auto-fit, minmax(300px, 1fr)); gap: 0 1.5rem; }
figure { margin: .5rem 0; } figure img { width: 100%; height: auto; border: 1px solid var(--line); }
figcaption { font-size: .85rem; color: var(--muted); }
nav ul { columns: 3; padding-left: 1.2rem; } code { font-size: .85em; }
.flag { font-weight: 600; color: var(--bad); }
@media print {
  body { max-width: none; padding: 0; font-size: 10pt; }
  nav { display: none; }
  section.sample { page-break-before: always; break-before: page; }
  figure, table, .summary { page-break-inside: avoid; break-inside: avoid; }
  a { color: inherit; text-decoration: none; }
  @page { size: A4; margin: 15mm; }
}
"""


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10})
    return plt


def _phi_top(ax) -> None:
    """A φ scale on top of a log-mm axis: ticks at whole φ (every second one on a wide range)."""
    import numpy as np

    lo, hi = ax.get_xlim()
    top = ax.twiny()
    top.set_xscale("log")
    top.set_xlim(lo, hi)
    p_hi, p_lo = math.floor(-math.log2(lo)), math.ceil(-math.log2(hi))  # φ at the left and right ends
    phis = np.arange(p_lo, p_hi + 1)
    step = 1 if phis.size <= 12 else 2
    phis = phis[phis % step == 0]
    top.set_xticks(2.0 ** (-phis.astype(float)), [f"{int(p)}" for p in phis])
    top.minorticks_off()
    top.set_xlabel("φ")


def sample_figure(sample) -> str:
    """Base64 PNG: cumulative % finer (left) and frequency in % per φ (right) against D (mm, log) with the
    φ scale on top; the sand/gravel and mud/sand limits and D10, D50, D90 marked."""
    import numpy as np
    from matplotlib.ticker import FuncFormatter

    plt = _plt()
    e = sample.edges
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.6, 3.6), constrained_layout=True)
    a1.plot(e, 100 * sample.cumulative, "-o", color="#1f6fb2", ms=3.5, lw=1.6)
    for p, ls in ((10, ":"), (50, "--"), (90, ":")):
        d = sample.percentile(p)
        a1.axvline(d, color="#888", lw=0.8, ls=ls)
        right = math.log(d / e[0]) < 0.6 * math.log(e[-1] / e[0])  # label on the roomier side of the line
        a1.annotate(
            f"D{p} {d:.3g} mm",
            (d, 2 + 0.9 * p),
            fontsize=8,
            color="#444",
            xytext=(3 if right else -3, 0),
            textcoords="offset points",
            ha="left" if right else "right",
        )
    a1.set_ylabel("% finer (by mass)")
    a1.set_ylim(0, 100)
    dens = 100 * sample.f / np.log2(e[1:] / e[:-1])
    a2.stairs(dens, e, fill=True, color="#9cc3e4", edgecolor="#1f6fb2", lw=1.2)
    a2.set_ylabel("frequency (% per φ)")
    a2.set_ylim(0, max(1.0, 1.1 * float(dens.max())))
    for ax, title in ((a1, "cumulative curve"), (a2, "frequency curve")):
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.set_xlabel("D (mm)")
        ax.set_xlim(e[0], e[-1])
        for lim in (0.063, 2.0):
            if e[0] < lim < e[-1]:
                ax.axvline(lim, color="#c9a227", lw=0.9)
        ax.grid(True, which="both", alpha=0.25)
        ax.set_title(title, loc="left")
        _phi_top(ax)
    return _png(fig)


def porosity_figure(result: dict[str, Any]) -> str:
    """Base64 PNG: every method's porosity as a dot (filled: valid; open red: flagged), the range of the
    valid ones shaded, the recommended value as a line, the surrogate with its interval, and the plausible
    range's outside greyed."""
    from .sample_porosity import PHYSICAL_RANGE

    plt = _plt()
    preds = result["predictions"]
    sm = result["summary"]
    n = len(preds)
    fig, ax = plt.subplots(figsize=(9.6, 0.42 * n + 1.3), constrained_layout=True)
    lo = min([p["porosity"] for p in preds] + [p["lower"] for p in preds if p["lower"] is not None] + [0.1])
    hi = max([p["porosity"] for p in preds] + [p["upper"] for p in preds if p["upper"] is not None] + [0.5])
    x0, x1 = max(0.0, lo - 0.03), min(1.0, hi + 0.03)
    ax.axvspan(x0, PHYSICAL_RANGE[0], color="#eeeeee", zorder=0)
    ax.axvspan(PHYSICAL_RANGE[1], x1, color="#eeeeee", zorder=0)
    if sm["n_valid"]:
        ax.axvspan(sm["min"], sm["max"], color="#d7e7f5", zorder=0.5, label="range of valid formulas")
    ax.axvline(sm["recommended"], color="#1f6fb2", lw=1.5, label=f"recommended {sm['recommended']:.3f}")
    for i, p in enumerate(preds):
        y = n - 1 - i
        bad = bool(p["flags"])
        if p["lower"] is not None:
            ax.errorbar(p["porosity"], y, xerr=[[p["porosity"] - p["lower"]], [p["upper"] - p["porosity"]]],
                        fmt="none", ecolor="#555", capsize=4, lw=1.2)  # fmt: skip
        ax.plot(p["porosity"], y, "o", ms=8, mfc="white" if bad else "#1f6fb2",
                mec="#c0392b" if bad else "#1f6fb2", mew=1.8)  # fmt: skip
        ax.annotate(f"{p['porosity']:.3f}", (p["porosity"], y), xytext=(7, 4), textcoords="offset points",
                    fontsize=8, color="#c0392b" if bad else "#222")  # fmt: skip
    ax.set_yticks(range(n), [p["method"] for p in reversed(preds)])
    ax.set_xlim(x0, x1)
    ax.set_ylim(-0.7, n - 0.3)
    ax.set_xlabel("porosity (−)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.plot([], [], "o", mfc="white", mec="#c0392b", mew=1.8, label="flagged")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    return _png(fig)


def _f(x, fmt: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, float | int):
        return format(x, fmt)
    return html.escape(str(x))


def _kv_table(rows: list[tuple[str, Any, str]]) -> str:
    body = "".join(
        f"<tr><th>{html.escape(k)}</th><td class='num'>{_f(v, fmt)}</td></tr>" for k, v, fmt in rows
    )
    return f"<table>{body}</table>"


def _statistics_html(st: dict[str, Any]) -> str:
    perc = [(f"D{p} (mm)", st[f"D{p}_mm"], ".4g") for p in (5, 10, 16, 25, 50, 75, 84, 90, 95)]
    phis = [(f"φ{p}", st[f"phi{p}"], ".3f") for p in (5, 10, 16, 25, 50, 75, 84, 90, 95)]
    fw = [
        ("mean M_G (φ)", st["fw_mean_phi"], ".3f"),
        ("mean (mm)", st["fw_mean_mm"], ".4g"),
        ("sorting σ_I (φ)", st["fw_sorting_phi"], ".3f"),
        ("skewness Sk_I", st["fw_skewness"], ".3f"),
        ("kurtosis K_G", st["fw_kurtosis"], ".3f"),
        ("sorting", st["fw_class_sorting"], ""),
        ("mean size", st["fw_class_mean"], ""),
        ("σφ, moments (φ)", st["moments_logarithmic_sorting_phi"], ".3f"),
    ]
    ratios = [
        ("D90/D10", st["D90/D10"], ".3f"),
        ("D90 − D10 (mm)", st["D90-D10_mm"], ".4g"),
        ("D75/D25", st["D75/D25"], ".3f"),
        ("D75 − D25 (mm)", st["D75-D25_mm"], ".4g"),
        ("φ(D10) − φ(D90)", st["phi(D10)-phi(D90)"], ".3f"),
        ("Trask So", st["trask_sorting_So"], ".3f"),
        ("Krumbein QDφ", st["krumbein_QD_phi"], ".3f"),
        ("Cu = D60/D10", st["Cu"], ".3g"),
        ("Cc", st["Cc"], ".3g"),
    ]
    modes = [(f"mode {k} (mm)", st.get(f"mode{k}_mm"), ".4g") for k in (1, 2, 3) if f"mode{k}_mm" in st]
    texture = [
        ("gravel (%)", st["gravel_percent"], ".1f"),
        ("sand (%)", st["sand_percent"], ".1f"),
        ("mud (%)", st["mud_percent"], ".1f"),
        ("Folk (1954) group", f"{st['folk_1954_group']} ({st['folk_1954_group_code']})", ""),
        ("sediment name", st["sediment_name"], ""),
        ("sample type", st["sample_type"], ""),
        *modes,
    ]
    from gravelbed.grains.statistics import WENTWORTH_CLASSES

    went = [(n, st[f"{n}_percent"], ".2f") for n, _, _ in WENTWORTH_CLASSES if st[f"{n}_percent"] > 0.005]
    parts = [
        ("percentiles", perc),
        ("φ percentiles (x % coarser)", phis),
        ("Folk & Ward (1957)", fw),
        ("ratios and sorting", ratios),
        ("texture", texture),
        ("Udden–Wentworth classes (%)", went),
    ]
    return (
        "<div class='grid'>" + "".join(f"<div><h3>{t}</h3>{_kv_table(r)}</div>" for t, r in parts) + "</div>"
    )


def _domain_cell(p: dict[str, Any]) -> str:
    """The surrogate's training-domain test ("inside (distance 0.37)"); empty for a formula."""
    dom = p.get("domain")
    if dom is None:
        return ""
    d = p.get("domain_distance")
    text = html.escape(dom) + (f" (distance {d:.3g})" if d is not None else "")
    return text if dom == "inside" else f"<span class='flag'>{text}</span>"


def _porosity_html(r: dict[str, Any]) -> str:
    rows = []
    for p in r["predictions"]:
        iv = f"{p['lower']:.3f} – {p['upper']:.3f}" if p["lower"] is not None else ""
        if iv and p.get("level") is not None:
            iv += f" ({100 * p['level']:.0f} %)"
        flags = "<br>".join(html.escape(f) for f in p["flags"]) or "—"
        cls = " class='flagged'" if p["flags"] else ""
        rows.append(
            f"<tr{cls}><td>{html.escape(p['method'])}</td><td>{html.escape(p['kind'])}</td>"
            f"<td class='num'>{p['porosity']:.3f}</td><td class='num'>{iv}</td>"
            f"<td class='small'>{_domain_cell(p)}</td><td class='small'>{flags}</td></tr>"
        )
    head = (
        "<tr><th>method</th><th>kind</th><th>porosity</th><th>interval</th><th>training domain</th>"
        "<th>flags</th></tr>"
    )
    return f"<table>{head}{''.join(rows)}</table>"


def _summary_html(r: dict[str, Any]) -> str:
    sm = r["summary"]
    rng = f"{sm['min']:.3f} – {sm['max']:.3f}"
    text = (
        f"<b>Recommended porosity {sm['recommended']:.3f}</b> — {html.escape(sm['basis'])}. "
        f"{'Valid' if sm['n_valid'] else 'All'} formulas span {rng} (median {sm['median']:.3f})."
    )
    sur = sm["surrogate"]
    if sur is not None:
        iv = f" [{sur['lower']:.3f} – {sur['upper']:.3f}]" if sur["lower"] is not None else ""
        where = "inside" if sur["in_domain"] else "<span class='flag'>outside</span>"
        d = sur.get("domain_distance")
        at = f" (distance {d:.3g} to the nearest training GSD)" if d is not None else ""
        text += f"<br>Surrogate: {sur['porosity']:.3f}{iv}, {where} its training domain{at}."
    return f"<div class='summary'>{text}</div>"


def _conductivity_html(r: dict[str, Any]) -> str:
    rows = []
    for c in r["conductivity"]:
        cls = "" if c["valid"] else " class='flagged'"
        fl = "<br>".join(html.escape(f) for f in c["flags"]) or "inside its range"
        rows.append(
            f"<tr{cls}><td>{html.escape(c['method'])}</td><td class='num'>{c['K_m_per_s']:.2e}</td>"
            f"<td class='small'>{fl}</td><td class='small'>{html.escape(c['source'])}</td></tr>"
        )
    n = r["summary"]["recommended"]
    t = r["conductivity"][0]["inputs"].get("temperature_c", 20.0) if r["conductivity"] else 20.0
    head = "<tr><th>method</th><th>K (m/s)</th><th>validity</th><th>source</th></tr>"
    cap = f"<p class='small muted'>at the recommended porosity n = {n:.3f}, water at {t:g} °C</p>"
    return f"{cap}<table>{head}{''.join(rows)}</table>"


def build_report(
    samples, results: list[dict[str, Any]], settings: dict[str, Any] | None = None, title: str = "", log=None
) -> str:
    """The HTML page (a str) for ``samples`` and their ``results``
    (:func:`gravelbed.workflows.sample_porosity.sample_results`). ``log(msg)`` is told of each sample
    drawn."""
    from .._version import __version__

    settings = settings or {}
    title = title or f"Grain size and porosity of {len(results)} sample{'s' if len(results) != 1 else ''}"
    when = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    nav = "".join(f"<li><a href='#s{i}'>{html.escape(r['name'])}</a></li>" for i, r in enumerate(results))
    overview = []
    for i, r in enumerate(results):
        sm, st = r["summary"], r["statistics"]
        overview.append(
            f"<tr><td><a href='#s{i}'>{html.escape(r['name'])}</a></td>"
            f"<td class='num'>{st['D50_mm']:.3g}</td>"
            f"<td class='num'>{st['moments_logarithmic_sorting_phi']:.2f}</td>"
            f"<td>{html.escape(st['folk_1954_group'])}</td><td class='num'>{sm['recommended']:.3f}</td>"
            f"<td class='num'>{sm['min']:.3f} – {sm['max']:.3f}</td><td class='num'>{sm['n_valid']}/"
            f"{sm['n_formulas']}</td></tr>"
        )
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<header><h1>{html.escape(title)}</h1><p class='muted small'>gravelbed {__version__} · {when}",
    ]
    files = settings.get("samples_files") or sorted({r.get("file", "") for r in results} - {""})
    if files:
        parts.append(" · files: " + ", ".join(f"<code>{html.escape(str(f))}</code>" for f in files))
    parts.append("</p></header>")
    parts.append(f"<nav><h3>Samples</h3><ul>{nav}</ul></nav>")
    parts.append(
        "<h2>Overview</h2><table><tr><th>sample</th><th>D50 (mm)</th><th>σφ</th><th>Folk (1954)</th>"
        "<th>recommended porosity</th><th>range</th><th>valid formulas</th></tr>"
        + "".join(overview)
        + "</table>"
    )
    for i, (s, r) in enumerate(zip(samples, results, strict=True)):
        if log is not None:
            log(f"drawing {r['name']}")
        src = (
            f" <span class='muted small'>({html.escape(r.get('file') or '')})</span>" if r.get("file") else ""
        )
        parts.append(f"<section class='sample' id='s{i}'><h2>{html.escape(r['name'])}{src}</h2>")
        parts.append(
            f"<figure><img alt='grain-size curves of {html.escape(r['name'])}' "
            f"src='data:image/png;base64,{sample_figure(s)}'><figcaption>Cumulative and frequency curves "
            "(mass), D in mm below and φ on top; yellow lines: 63 µm and 2 mm.</figcaption></figure>"
        )
        parts.append("<h3>Porosity</h3>" + _summary_html(r))
        parts.append(
            f"<figure><img alt='porosity by method for {html.escape(r['name'])}' "
            f"src='data:image/png;base64,{porosity_figure(r)}'><figcaption>Porosity by method: filled dots "
            "are valid for this sample, open red dots flagged; blue band: range of the valid formulas; grey: "
            "outside the plausible range.</figcaption></figure>"
        )
        parts.append(_porosity_html(r))
        parts.append("<h3>Hydraulic conductivity</h3>" + _conductivity_html(r))
        parts.append("<h3>Statistics</h3>" + _statistics_html(r["statistics"]))
        if r["notes"]:
            items = "".join(f"<li>{html.escape(n)}</li>" for n in r["notes"])
            parts.append(f"<h3>Notes on reading</h3><ul class='small'>{items}</ul>")
        parts.append("</section>")
    if settings:
        rows = "".join(
            f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
            for k, v in settings.items()
        )
        parts.append(f"<h2>Settings</h2><table class='small'>{rows}</table>")
    parts.append("</body></html>\n")
    return "".join(parts)


def write_report(path, text: str) -> None:
    """Write the page atomically."""
    from gravelbed.io.atomic import atomic_write_text

    atomic_write_text(path, text)
