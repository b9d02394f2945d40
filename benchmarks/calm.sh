#!/usr/bin/env bash
# Run one command in a calm window (issue 13: speed goals are measured only in calm rounds).
#
#   benchmarks/calm.sh COMMAND [ARGS...]
#   benchmarks/calm.sh benchmarks/calm_round.sh run /tmp/calm-out
#   benchmarks/calm.sh python -m benchmarks.peers --cases uniform_pour,mixture_pour --no-readme
#
# Every process whose name matches CALM_PATTERN (below; override it in the environment) and that
# is not a descendant of this script is stopped with SIGSTOP before COMMAND starts, and again every
# second while it runs, so that jobs started later (a campaign worker, a compiler) are stopped too;
# all of them get SIGCONT when COMMAND ends, fails or is interrupted (Ctrl-C, SIGTERM). Processes
# are told apart by ancestry, not by session: mpirun starts its ranks in sessions of their own, and
# a freezer that spared only its own session stopped the peer engine's ranks in the middle of a
# measured run. The stopped pids are listed in $CALM_FROZEN (printed at the start): if this script
# is killed with SIGKILL, resume them with `xargs kill -CONT < FILE`. (Started in the background, by
# `nohup` or `&`, a shell ignores SIGINT for good: stop it with SIGTERM.)
#
# Exit status: COMMAND's; 2 for a usage error.
set -uo pipefail

if [[ $# -lt 1 || $1 == -h || $1 == --help ]]; then
    sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'
    [[ $# -lt 1 ]] && exit 2
    exit 0
fi

CALM_PATTERN="${CALM_PATTERN:-^(python|python3|rustc|cargo|cargo-clippy|clippy-driver|valgrind|callgrind-amd64|cachegrind-amd64|memcheck-amd64-|case_speed|bed_speed|stages|throughput|cc|ld|lmp|liggghts|mpirun|orted|prterun|prted|maturin|pytest|ruff|build-script-bu|gravelbed|pour_speed|mix_speed)}"
CALM_FROZEN="${CALM_FROZEN:-${TMPDIR:-/tmp}/calm-frozen.$$}"
ROOT=$$
RUNNING="$CALM_FROZEN.running"
: > "$CALM_FROZEN"
: > "$RUNNING"

freeze_once() {
    ps -eo pid=,ppid=,comm= | awk -v root="$ROOT" -v pat="$CALM_PATTERN" '
        { parent[$1] = $2; name[$1] = $3 }
        END {
            for (p in name) {
                if (name[p] !~ pat) continue
                q = p; mine = 0
                while (q > 1) { if (q == root) { mine = 1; break }; q = parent[q] }
                if (!mine) print p
            }
        }' | while read -r p; do
        kill -STOP "$p" 2> /dev/null && echo "$p" >> "$CALM_FROZEN"
    done
}

resume() {
    # the freezer finishes its current pass and exits (killing it mid-pass could leave a process
    # stopped after the resume below)
    rm -f "$RUNNING"
    [[ -n ${FREEZER:-} ]] && wait "$FREEZER" 2> /dev/null
    sort -u "$CALM_FROZEN" | xargs -r kill -CONT 2> /dev/null
    echo "calm.sh: resumed $(sort -u "$CALM_FROZEN" | wc -l) processes" >&2
    rm -f "$CALM_FROZEN"
}
trap resume EXIT
# the command runs in the background and is waited for, so that a signal to this script is handled
# at once (bash defers traps until a foreground command ends) and passed on to the command
trap '[[ -n ${CHILD:-} ]] && kill -INT "$CHILD" 2> /dev/null; exit 130' INT
trap '[[ -n ${CHILD:-} ]] && kill -TERM "$CHILD" 2> /dev/null; exit 143' TERM

freeze_once
(while [[ -e $RUNNING ]]; do freeze_once; sleep 1; done) &
FREEZER=$!
echo "calm.sh: stopped $(sort -u "$CALM_FROZEN" | wc -l) processes (list: $CALM_FROZEN); $(uptime)" >&2
sleep 3
"$@" &
CHILD=$!
wait "$CHILD"
status=$?
echo "calm.sh: done; $(uptime)" >&2
exit $status
