"""Options that several commands take, declared once: ``porosity``, ``report``, ``predict`` and
``model-input`` read users' grain-size samples and feed the shipped surrogate, so they share the sample-file
options (layout, sheet, header row, rows to skip, percentile fit) and the surrogate options (model file,
friction, protocol, interval level). Each alias is a typer parameter type (``Annotated``): a command writes
``friction: Friction = None`` and gets the same flag and ``--help`` text as every other command."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer


class Layout(StrEnum):
    """File layouts of ``gravelbed porosity --layout``: gravelbed.io.samples.LAYOUTS (not imported here:
    numpy; tests/test_layering.py keeps the two equal)."""

    auto = "auto"
    sieve = "sieve"
    finer = "finer"
    classes = "classes"
    diameters = "diameters"
    percentiles = "percentiles"


class PercentileFit(StrEnum):
    """How a percentile table becomes a curve (:meth:`GrainSizeSample.from_percentiles`)."""

    lognormal = "lognormal"
    interpolate = "interpolate"


#: Upper limits of counts on the command line (a typo of 100000000 planes or threads hung the machine; the
#: limits are far above any useful value): worker threads, planes of a profile or dataset, hidden units.
MAX_THREADS = 1024
MAX_PLANES = 100_000
MAX_HIDDEN = 4096

#: The largest ``--seed`` (train, baselines, dataset, reproduce): numpy's and scikit-learn's seeds are
#: 0 … 2**32 − 1, as a campaign design's ``seed`` (gravelbed.workflows.campaign.design).
MAX_SEED = 2**32 - 1

#: gravelbed.learn.features.DEFAULT_FRICTION and PROTOCOLS (not imported here: numpy; tests/test_layering.py
#: keeps the copies equal): the packing factors of the shipped sample-level surrogate, shown in --help
DEFAULT_FRICTION = 0.35
PROTOCOLS = ("poured", "vibrated")

MODEL_HELP = (
    "surrogate model JSON, either kind (gravelbed train; default: the shipped sample-level model "
    "porosity-sample-v2.json)"
)
NO_MODEL_HELP = "the formulas only, no surrogate"
FRICTION_HELP = (
    f"grain friction coefficient, an input of a sample-level model (default {DEFAULT_FRICTION:g}; "
    "accepted 0-10, outside the training range flagged)"
)
PROTOCOL_HELP = (
    f"packing protocol, an input of a sample-level model: {' | '.join(PROTOCOLS)} (default poured)"
)


def model_argument(model: Path | None, no_model: bool) -> Any:
    """The ``model`` argument of gravelbed.workflows.sample_porosity for ``--model`` / ``--no-model``: the
    user's file, None (formulas only) or "shipped" (gravelbed.workflows.sample_porosity.SHIPPED, the
    default)."""
    if model is not None and no_model:
        raise ValueError("--model and --no-model: give one of them (--no-model: the formulas only)")
    if no_model:
        return None
    return model if model is not None else "shipped"


def check_seed(seed: int) -> int:
    """``--seed``, checked before anything runs: a whole number in [0, :data:`MAX_SEED`] (``-1`` gave numpy's
    own "Seed must be between 0 and 2**32 - 1", or "expected non-negative integer", without the option)."""
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"--seed = {seed}: must be a whole number in [0, {MAX_SEED}] (0 to 2**32 - 1)")
    return seed


# -- the surrogate ------------------------------------------------------------------------------
ModelFile = Annotated[Path | None, typer.Option("--model", help=MODEL_HELP)]
NoModel = Annotated[bool, typer.Option("--no-model", help=NO_MODEL_HELP)]
Friction = Annotated[float | None, typer.Option("--friction", help=FRICTION_HELP)]
Protocol = Annotated[str | None, typer.Option("--protocol", help=PROTOCOL_HELP)]
Level = Annotated[float | None, typer.Option("--level", help="interval level (default: the model's)")]

# -- users' sample files and the formulas ---------------------------------------------------------
SampleLayout = Annotated[Layout, typer.Option("--layout", help="file layout (default: detect)")]
Sheet = Annotated[
    str | None,
    typer.Option(
        "--sheet", help="XLSX sheet name, 0-based index, or '*' for every sheet (default: the first)"
    ),
]
HeaderRow = Annotated[
    int | None,
    typer.Option("--header-row", help="row number (1-based) of the table's header (default: detect)"),
]
SkipRows = Annotated[
    int | None, typer.Option("--skip-rows", help="rows above the header to skip (default: detect)")
]
Percentiles = Annotated[
    PercentileFit, typer.Option("--percentiles", help="how a percentile table becomes a curve")
]
N0 = Annotated[float, typer.Option("--n0", help="monosized porosity of the packing models")]
Temperature = Annotated[
    float, typer.Option("--temperature", help="water temperature (°C) for the conductivity")
]
