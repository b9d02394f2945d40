#!/usr/bin/env bash
# One calm round of the native engine's speed, this branch against main, in one window
# (issue 13 section 4). Wall-clock numbers mean something only with the campaign paused and the
# machine otherwise idle, so the work is split in two:
#
#   benchmarks/calm_round.sh prepare      # any time (builds, pours; ~10 min of compiling)
#   benchmarks/calm.sh benchmarks/calm_round.sh run OUTDIR   # in a calm window: ~3.5 min on 2 idle cores
#
# `prepare` builds this checkout's `bed_speed` example and Python extension
# (python/gravelbed/_dem.abi3.so), builds main's `bed_speed` from `git archive` of MAIN (default
# /work/main, branch main) into /tmp/calm-main, and pours the cached settled beds of 1000, 2000
# and 20000 grains (bed_speed caches them as $TMPDIR/gravelbed_bed_N.ck; both builds read the
# same beds). Main's extension is MAIN/python/gravelbed/_dem.abi3.so as installed.
#
# `run` measures, main and this build alternately:
#   1. thread scaling: `bed_speed N T STEPS` (settled uniform 8 mm bed, best of 3) for
#      N = 1000, 2000, 20000 and T = 1, 2;
#   2. `python -m benchmarks.peers --cases uniform,binary014 --engines native,liggghts
#      --repeat 1 --no-readme --json OUTDIR/peers-BUILD.json` with main's package and extension,
#      then with this checkout's;
# and prints a summary (summary.txt): particle-steps/s, thread speed-ups, native / LIGGGHTS and
# this / main. Every run records its host steal share (peers) or CPU time (bed_speed); read
# the figures only if steal stayed near 0 %.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MAIN="${MAIN:-/work/main}"
MAIN_BUILD="${MAIN_BUILD:-/tmp/calm-main}"
THIS_BIN="$HERE/target/release/examples/bed_speed"
MAIN_BIN="$MAIN_BUILD/target/release/examples/bed_speed"
# grains:steps of the bed_speed runs (each best of 3; ~1e7 particle-steps per run)
BEDS="1000:3000 2000:2000 20000:300"

prepare() {
    cd "$HERE"
    nice -n 10 cargo build --release --example bed_speed -p gravelbed-dem
    rm -rf /tmp/calm-wheel && nice -n 10 maturin build --release -o /tmp/calm-wheel -q
    (cd /tmp/calm-wheel && unzip -o -q ./*.whl 'gravelbed/_dem.abi3.so' \
        && cp gravelbed/_dem.abi3.so "$HERE/python/gravelbed/")
    rm -rf "$MAIN_BUILD/src" && mkdir -p "$MAIN_BUILD/src"
    git -C "$MAIN" archive main | tar -x -C "$MAIN_BUILD/src"
    (cd "$MAIN_BUILD/src" && CARGO_TARGET_DIR="$MAIN_BUILD/target" \
        nice -n 10 cargo build --release --example bed_speed -p gravelbed-dem)
    for nb in $BEDS; do
        "$THIS_BIN" "${nb%%:*}" 2 1 > /dev/null   # pours and caches the bed once
    done
    echo "prepared: $THIS_BIN, $MAIN_BIN, extension in $HERE/python/gravelbed/"
}

run() {
    local out="${1:?usage: calm_round.sh run OUTDIR}"
    mkdir -p "$out"
    out="$(cd "$out" && pwd)"
    [[ -x "$THIS_BIN" && -x "$MAIN_BIN" ]] || { echo "run 'prepare' first" >&2; exit 2; }
    local t0=$SECONDS
    : > "$out/bed_speed.txt"
    for nb in $BEDS; do
        local n="${nb%%:*}" steps="${nb##*:}"
        for build in main this; do
            local bin="$THIS_BIN"
            [[ $build == main ]] && bin="$MAIN_BIN"
            for t in 1 2; do
                local rate
                rate=$("$bin" "$n" "$t" "$steps" | sed -n 's/.*settled bed \([0-9.e+]*\) particle.*/\1/p')
                echo "$build $n $t $rate" | tee -a "$out/bed_speed.txt"
            done
        done
    done
    cd "$HERE"
    for build in main this; do
        local pp="$HERE/python"
        [[ $build == main ]] && pp="$MAIN/python"
        PYTHONPATH="$pp" python -m benchmarks.peers --cases uniform,binary014 \
            --engines native,liggghts --repeat 1 --no-readme --json "$out/peers-$build.json" \
            > "$out/peers-$build.log" 2>&1
    done
    python - "$out" <<'EOF' | tee "$out/summary.txt"
import json, sys
from pathlib import Path

out = Path(sys.argv[1])
rates = {}
for line in (out / "bed_speed.txt").read_text().split("\n"):
    if line.strip():
        b, n, t, r = line.split()
        rates[(b, int(n), int(t))] = float(r)
print("bed_speed (settled 8 mm bed), particle-steps/s:")
print("| grains | main 1 t | main 2 t | main speed-up | this 1 t | this 2 t | this speed-up | this / main (2 t) |")
print("|---|---|---|---|---|---|---|---|")
for n in sorted({k[1] for k in rates}):
    m1, m2, t1, t2 = (rates[(b, n, t)] for b, t in (("main", 1), ("main", 2), ("this", 1), ("this", 2)))
    print(f"| {n} | {m1:.3g} | {m2:.3g} | {m2 / m1:.2f}x | {t1:.3g} | {t2:.3g} | {t2 / t1:.2f}x | {t2 / m2:.2f}x |")
print("\nbenchmarks.peers (one round each), particle-steps/s (host steal):")
print("| case | build | native | liggghts | native / liggghts |")
print("|---|---|---|---|---|")
nat = {}
for build in ("main", "this"):
    for r in json.loads((out / f"peers-{build}.json").read_text()):
        e = r["engines"]
        nv, lv = e.get("native", {}), e.get("liggghts", {})
        fmt = lambda v: f"{v['psps']:.3g} (st {100 * (v.get('steal') or 0):.0f} %)" if "psps" in v else "-"
        ratio = f"{nv['psps'] / lv['psps']:.2f}x" if "psps" in nv and "psps" in lv else "-"
        nat[(r.get("case", "?"), build)] = nv.get("psps")
        print(f"| {r.get('case', '?')} | {build} | {fmt(nv)} | {fmt(lv)} | {ratio} |")
for case in sorted({c for c, _ in nat}):
    a, b = nat.get((case, "main")), nat.get((case, "this"))
    if a and b:
        print(f"{case}: native this / main = {b / a:.2f}x")
EOF
    echo "calm round took $((SECONDS - t0)) s; results in $out"
}

case "${1:-}" in
    prepare) prepare ;;
    run) run "${2:-}" ;;
    *) echo "usage: benchmarks/calm_round.sh prepare | run OUTDIR" >&2; exit 2 ;;
esac
