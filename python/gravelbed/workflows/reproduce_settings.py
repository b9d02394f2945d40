"""The settings of the reproduction's analysis stages (:class:`ReproduceSettings`, :func:`make_settings`).

A module of their own, below both :mod:`gravelbed.workflows.reproduce` (which runs the stages with them)
and :mod:`gravelbed.workflows.reproduce_tables` (whose Tables 5/6 preamble names them), so that neither of
those imports the other for a type; ``gravelbed.workflows.reproduce`` re-exports both names.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ReproduceSettings", "make_settings"]


class ReproduceSettings(BaseModel):
    """Parameters of the analysis stages (the DEM is set by the two scenarios)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    z_planes: Annotated[int, Field(ge=10, le=100_000)] = 500
    """planes along the depth (paper: 500)"""
    x_planes: Annotated[int, Field(ge=10, le=100_000)] = 800
    """planes along the flume (paper: 800)"""
    classify_by: Literal["sphere", "section"] = "section"
    """grain-size class of a cut grain: its circle on the plane (paper eq. 8) or the grain's own diameter"""
    fig9_slabs: Annotated[int, Field(ge=2, le=1000)] = 10
    """slabs of the volumetric fine-fraction profile of Fig. 9 (the paper reduced 500 points to 10)"""
    split_seed: Annotated[int, Field(ge=0)] = 0
    """seed of the random 80/20 split of planes (the paper's split)"""
    hidden: Annotated[int, Field(ge=1, le=1024)] = 8
    """hidden units of the FNN (paper: 8)"""
    n_ensemble: Annotated[int, Field(ge=1, le=100)] = 5
    """networks per dataset; the prediction is their mean (paper: 1)"""
    max_iter: Annotated[int, Field(ge=1, le=1_000_000)] = 2000
    """Adam epochs at most (early stopping on a validation share of the training planes)"""
    fnn_seed: Annotated[int, Field(ge=0)] = 0
    """seed of the FNN initialisation and minibatches"""
    threads: Annotated[int, Field(ge=1)] | None = None
    """DEM worker threads (results do not depend on it)"""


def make_settings(**values) -> ReproduceSettings:
    """``ReproduceSettings(**values)``; bad values raise one ``ValueError`` naming each field and rule."""
    from pydantic import ValidationError

    try:
        return ReproduceSettings(**values)
    except ValidationError as e:
        msgs = [
            f"{'.'.join(map(str, err['loc']))}: {err['msg']} (got {err.get('input')!r})" for err in e.errors()
        ]
        raise ValueError("; ".join(msgs)) from None
