"""The file-size rule of ARCHITECTURE.md ("File size"), kept by a test so that it cannot rot.

A source file outside the tests that is longer than ``LIMIT`` lines must say why in its module
documentation, with a sentence that starts "Size (~N lines" (N within ``SLACK`` of its real length, so that
the stated size is not a fossil of an older file), and ARCHITECTURE.md must name it in its file-size list.
Rust files count up to their ``#[cfg(test)]`` module: unit tests kept beside the code are tests.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 600
SLACK = 0.1
SIZE = re.compile(r"Size \(~(\d+) lines")


def _sources() -> list[Path]:
    """Every Python and Rust source file of the package, the crates and the benchmarks, tests excluded."""
    files = [*(ROOT / "python" / "gravelbed").rglob("*.py"), *(ROOT / "benchmarks").glob("*.py")]
    for crate in (ROOT / "crates").iterdir():
        for sub in ("src", "examples", "benches"):
            files += [p for p in (crate / sub).rglob("*.rs") if p.name != "tests.rs"]
    return sorted(files)


def _code_lines(path: Path) -> list[str]:
    lines = path.read_text(encoding="utf-8").splitlines()
    if path.suffix == ".rs":
        for k, line in enumerate(lines):
            if line.strip() == "#[cfg(test)]":
                return lines[:k]
    return lines


def _module_doc(path: Path, lines: list[str]) -> str:
    """The module documentation: the leading docstring (Python) or the leading ``//!`` lines (Rust)."""
    if path.suffix == ".rs":
        doc = []
        for line in lines:
            if not line.startswith("//!"):
                break
            doc.append(line[3:])
        return " ".join(s.strip() for s in doc)
    text = "\n".join(lines)
    m = re.match(r'\s*(?:#[^\n]*\n\s*)*(?:"""|\'\'\')(.*?)(?:"""|\'\'\')', text, re.S)
    return " ".join(m.group(1).split()) if m else ""


def test_the_source_files_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in _sources()}
    assert "python/gravelbed/learn/portable.py" in names
    assert "crates/dem/src/pipeline/forces.rs" in names
    assert "benchmarks/peers.py" in names


def test_every_long_file_gives_its_size_and_reason_and_is_listed():
    architecture = (ROOT / "ARCHITECTURE.md").read_text(encoding="utf-8")
    listed = architecture.split("## File size", 1)[1].split("\n## ", 1)[0]
    problems = []
    for path in _sources():
        lines = _code_lines(path)
        if len(lines) <= LIMIT:
            continue
        rel = path.relative_to(ROOT).as_posix()
        m = SIZE.search(_module_doc(path, lines))
        if m is None:
            problems.append(f"{rel}: {len(lines)} lines and no 'Size (~N lines' reason in its module doc")
        elif abs(int(m.group(1)) - len(lines)) > SLACK * len(lines):
            problems.append(f"{rel}: {len(lines)} lines, its module doc says ~{m.group(1)}")
        short = rel.removeprefix("python/gravelbed/")
        if short not in listed:
            problems.append(f"{rel}: not named in ARCHITECTURE.md's file-size list (as {short!r})")
    assert not problems, "\n".join(problems)


def test_the_rule_sees_a_long_file_without_a_reason(tmp_path):
    long_file = tmp_path / "long.py"
    long_file.write_text('"""A module."""\n' + "x = 1\n" * (LIMIT + 5), encoding="utf-8")
    lines = _code_lines(long_file)
    assert len(lines) > LIMIT
    assert SIZE.search(_module_doc(long_file, lines)) is None
    rust = tmp_path / "long.rs"
    rust.write_text(
        "//! A module.\n//! Size (~610 lines, one job).\n" + "fn f() {}\n" * 608, encoding="utf-8"
    )
    assert SIZE.search(_module_doc(rust, _code_lines(rust))).group(1) == "610"
