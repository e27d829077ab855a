#!/usr/bin/env bash
# Time two builds of firn against each other on a shared host: PAIRS pairs of runs of the same
# `firn` command line, the two binaries alternating (A B, then B A, ...), one process per run.
# Prints one line per run: the binary's name and the run's last line of output (for
# `firn bench`, its JSON). Compare the pairs' ratios, not runs far apart: the host's load
# shifts between runs.
#
#   benches/ab.sh OLD_FIRN NEW_FIRN PAIRS bench --case corotated-1m --steps 20
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "usage: $0 OLD_FIRN NEW_FIRN PAIRS ARGS..." >&2
  exit 2
fi
old=$1
new=$2
pairs=$3
shift 3
for k in $(seq "$pairs"); do
  if [ $((k % 2)) = 1 ]; then order=("$old" "$new"); else order=("$new" "$old"); fi
  for b in "${order[@]}"; do
    echo "$b $("$b" "$@" 2>&1 | tail -1)"
  done
done
