"""The grain-size classes of the paper's two data classifications: the one home of their edges.

Data-classification-1 splits the solid of a plane into nine classes by diameter, with the inner edges
:data:`PAPER_CLASS_EDGES_MM` (0.125 … 16 mm, a φ series: every edge twice the one before); classes are
[e_{j-1}, e_j) with open ends below the first and above the last edge (paper eqs. 8-10).
Data-classification-2 has the one edge :data:`C2_EDGE_MM` (2 mm, the sand/gravel boundary): fines and
gravel. The datasets, the surrogate's inputs, the section profiles' default classes and the figures all
take the edges from here.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["PAPER_CLASS_EDGES_MM", "C2_EDGE_MM", "class_labels"]

#: inner class edges of Data-classification-1, mm (nine classes f1 … f9)
PAPER_CLASS_EDGES_MM: tuple[float, ...] = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
#: the one edge of Data-classification-2, mm: fines (d < 2 mm) and gravel
C2_EDGE_MM: float = 2.0


def class_labels(edges_mm: Sequence[float]) -> list[str]:
    """Labels of the len(edges_mm) + 1 classes of ``edges_mm`` (mm), finest first: ``"d < 0.125 mm"``,
    ``"0.125 <= d < 0.25 mm"``, …, ``"d >= 16 mm"``."""
    e = list(edges_mm)
    labels = [f"d < {e[0]:g} mm"]
    labels += [f"{a:g} <= d < {b:g} mm" for a, b in zip(e[:-1], e[1:], strict=True)]
    labels.append(f"d >= {e[-1]:g} mm")
    return labels
