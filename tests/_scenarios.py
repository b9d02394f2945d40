"""A tiny scenario for the CLI tests: twelve 6 mm grains inserted in a 4 × 4 × 8 cm box and settled for 0.02 s
(a pack that runs in about a second; the shared fixture of the no-data-loss and bad-input tests)."""

TWELVE_GRAINS_TOML = """\
[simulation]
seed = 3
threads = 1
[container]
kind = "box"
size = [0.04, 0.04, 0.08]
[[stages]]
type = "insert"
gsd = { kind = "uniform", d = 0.006 }
count = 12
[[stages]]
type = "settle"
max_time = 0.02
"""
