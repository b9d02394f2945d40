"""The ``gravelbed`` command line: the one face of the package that prints, and the only importer of typer
and rich.

    gravelbed pack SCENARIO.toml -o OUTDIR [--resume] [--threads N] [--engine native|liggghts|lammps]
    gravelbed export SNAPSHOT.h5 --format lammps-dump|vtk -o FILE
    gravelbed export [MODEL.json | --model M] --format fortran|c -o gravelbed_porosity.f90|.c
        (default model: the shipped sample-level one; per-plane models: [--default-location L])
    gravelbed import DUMP -o SNAPSHOT.h5 [--container-from SCENARIO.toml]
    gravelbed info SNAPSHOT.h5
    gravelbed demo [-o DIR]
    gravelbed campaign DESIGN.toml -o DIR [--jobs N] [--threads T] [--scheduler tcp://HOST:PORT]

One file per command group declares its commands on the app of :mod:`._app`; each command parses its
options, calls one domain function and prints what it returns. The groups are imported here, explicitly;
the heavy libraries (numpy, pandas, scipy, matplotlib, scikit-learn) are imported inside the command bodies,
so ``gravelbed --help`` starts without them. Errors print one red line (no traceback) and exit with status 2.
"""

from __future__ import annotations

import sys


def _interrupted_at_start() -> None:
    print("gravelbed: error: interrupted during start-up; nothing was done", file=sys.stderr)
    raise SystemExit(2)


try:  # Ctrl-C while the libraries load: one line, not a traceback from inside an import
    from ._app import app, main, one_line_summaries, tidy_output_paths

    # the command groups, in the order `gravelbed --help` lists their commands
    # isort: off
    from . import pack, campaign, files, sections, learn, porosity, report, coupling
    from . import infiltration, validate, reproduce
    # isort: on

    one_line_summaries()
    tidy_output_paths()
except KeyboardInterrupt:
    _interrupted_at_start()

__all__ = ["app", "main"]
__all__ += ["pack", "campaign", "files", "sections", "learn", "porosity", "report", "coupling"]
__all__ += ["infiltration", "validate", "reproduce"]
