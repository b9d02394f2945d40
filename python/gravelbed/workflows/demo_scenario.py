"""The demo's scenario (:data:`DEMO_SCENARIO`) and its grain count, in a module of their own without numpy, so
that the CLI can show the default of ``gravelbed demo --grains`` without importing the demo."""

from __future__ import annotations

__all__ = ["DEMO_GRAINS", "DEMO_SCENARIO"]

DEMO_GRAINS = 2500
"""Grains the demo pours unless told otherwise (``gravelbed demo --grains``)."""

DEMO_SCENARIO = f"""\
# gravelbed demo: a small poured bed of log-normal gravel in water (Table-1 materials).
[simulation]
seed = 2021
rayleigh_fraction = 0.15

[[materials]]
name = "gravel"          # Table 1: 2350 kg/m3, E = 5e6 Pa, nu = 0.45, mu = 0.35, e = 0.4

[container]
kind = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.07, 0.07, 0.30]
open_top = true

[fluid]
density = 1000.0
dynamic_viscosity = 1.0e-3
drag = true

[[stages]]
type = "insert"
name = "pour"
gsd = {{ kind = "lognormal", d_m = 0.006, sigma_g = 1.25, truncate_sigma = 2.0 }}
count = {DEMO_GRAINS}

[[stages]]
type = "settle"
name = "settle"
max_time = 3.0
min_time = 0.3

[output]
snapshot = "snapshot.h5"
checkpoint_interval = 30.0
"""
