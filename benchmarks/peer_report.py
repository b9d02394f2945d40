"""The tables of the peer benchmarks and their block in benchmarks/README.md (see :mod:`benchmarks.peers`).

:func:`table` gives one row per case (each engine's median-speed round, native / peer ratios taken round by
round, :func:`ratio_stats`); :func:`rounds_table` every round, with the ratio only where both runs were
calm (host steal below :data:`CALM_STEAL`); :func:`write_readme` puts both, with the command and the
machine, between the ``<!-- MARKER:begin/end -->`` lines of the README (a new section when absent).
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
README = HERE / "README.md"


def ratio_stats(result: dict, peer: str) -> tuple[float, float, float] | None:
    """(median, min, max) over the rounds of native / ``peer`` particle-steps per second, each ratio
    taken within one round (the two runs minutes apart, under similar host load)."""
    rs = [
        rd["native"]["psps"] / rd[peer]["psps"]
        for rd in result.get("rounds", [])
        if "psps" in rd.get("native", {}) and "psps" in rd.get(peer, {})
    ]
    if not rs:
        return None
    return float(np.median(rs)), min(rs), max(rs)


def _fmt_e(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def table(results: list[dict], engines: list[str]) -> str:
    cols = ["case", "grains", "steps × dt", *engines, *(f"native / {e}" for e in engines if e != "native")]
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    rows = []
    for r in results:
        cells = [r["title"], str(r["n"]), f"{r['steps']} × {r['dt']:g} s"]
        nat = r["engines"].get("native", {}).get("psps")
        for e in engines:
            v = r["engines"].get(e, {})
            if "error" in v:
                cells.append("failed")
                continue
            s = _fmt_e(v.get("psps"))
            extra = []
            if v.get("neigh_share") is not None:
                extra.append(f"neigh {100 * v['neigh_share']:.0f} %")
            if v.get("neighbor_builds") is not None:
                extra.append(f"{v['neighbor_builds']} builds")
            if v.get("peak_mb") is not None:
                extra.append(f"{v['peak_mb']:.0f} MB")
            extra += host_notes(v)
            cells.append(s + (f" ({', '.join(extra)})" if extra else ""))
        for e in engines:
            if e == "native":
                continue
            st = ratio_stats(r, e)
            if st is None:
                p = r["engines"].get(e, {}).get("psps")
                cells.append(f"{nat / p:.2f}×" if nat and p else "—")
            elif len(r["rounds"]) == 1:
                cells.append(f"{st[0]:.2f}×")
            else:
                cells.append(f"{st[0]:.2f}× ({st[1]:.2f}–{st[2]:.2f})")
        rows.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def rounds_note(results: list[dict]) -> str:
    k = max((len(r.get("rounds", [])) for r in results), default=1)
    if k <= 1:
        return ""
    return (
        f"{k} rounds per case, engines in rotated order; each engine's figures are from its median-speed "
        "round; ratios: median over the rounds of native / peer within a round (range in brackets).\n\n"
    )


CALM_STEAL = 0.15  # a run is "calm" when the host took less than this share of the CPU time during it


def rtt_label(rtt: list[float]) -> str:
    """The core-to-core round trip before and after a run, ns: one figure when they agree within
    a factor 1.5, both (before → after) when the host moved the cores during the run."""
    a, b = rtt
    if max(a, b) <= 1.5 * min(a, b):
        return f"rtt {0.5 * (a + b):.0f} ns"
    return f"rtt {a:.0f} → {b:.0f} ns"


def host_notes(run: dict) -> list[str]:
    """What the host did during one run, as the tables print it: steal share and core round trip
    (each only where recorded)."""
    notes = [] if run.get("steal") is None else [f"st {100 * run['steal']:.0f} %"]
    if run.get("core_rtt_ns") is not None:
        notes.append(rtt_label(run["core_rtt_ns"]))
    return notes


def rounds_table(results: list[dict], engines: list[str]) -> str:
    """Every round: particle-steps/s (steal) per engine, and native / peer where both runs were calm."""
    peers_ = [e for e in engines if e != "native"]
    calm_cols = " | ".join(f"calm native / {e}" for e in peers_)
    head = "| case | round | " + " | ".join(engines) + " | " + calm_cols
    head += " |\n|" + "---|" * (2 + len(engines) + len(peers_)) + "\n"
    rows = []
    for r in results:
        for k, rd in enumerate(r.get("rounds", []), start=1):
            cells = [r["case"], str(k)]
            for e in engines:
                v = rd.get(e, {})
                if "psps" not in v:
                    cells.append("failed" if e in rd else "—")
                    continue
                notes = host_notes(v)
                cells.append(_fmt_e(v["psps"]) + (f" ({', '.join(notes)})" if notes else ""))
            nat = rd.get("native", {})
            for e in peers_:
                v = rd.get(e, {})
                calm = all(
                    "psps" in x and x.get("steal") is not None and x["steal"] < CALM_STEAL for x in (nat, v)
                )
                cells.append(f"{nat['psps'] / v['psps']:.2f}×" if calm else "—")
            rows.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def write_readme(
    results,
    engines,
    command: str,
    mpi: int,
    threads: int,
    marker: str = "peers-benchmark",
    heading: str = "Native vs LIGGGHTS vs LAMMPS",
) -> None:
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    block = (
        f"<!-- {marker}:begin -->\n"
        f"Measured {stamp} on {platform.node() or 'this machine'} ({os.cpu_count()} cores, load average "
        f"before/after ≈ {load[0]:.1f}); native {threads} threads, peers `mpirun -np {mpi}`.\n"
        f"Command: `{command}`\n\n"
        "Particle-steps per second (higher is better); in brackets: the peers' neighbour-list share of the "
        "loop time, neighbour-list builds, peak memory (peers: largest per-rank figure the engine prints; "
        "native: max RSS of its process), st: share of the machine's CPU time taken by the host "
        "(steal) during that run, rtt: the core-to-core round trip before and after it (a second thread "
        "or rank gains little when the host has put the cores far apart, ~300 ns or more).\n\n"
        + rounds_note(results)
        + table(results, engines)
        + (
            f"\nRound by round (calm: steal below {100 * CALM_STEAL:.0f} % in both runs of the ratio):\n\n"
            + rounds_table(results, engines)
            if max((len(r.get("rounds", [])) for r in results), default=1) > 1
            else ""
        )
        + f"<!-- {marker}:end -->\n"
    )
    text = README.read_text() if README.exists() else ""
    begin, end = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->\n"
    if begin in text:
        a = text.index(begin)
        b = text.index(end) + len(end)
        text = text[:a] + block + text[b:]
    else:
        text = (text.rstrip() + "\n\n" if text else "") + f"## {heading}\n\n" + block
    README.write_text(text)
