#!/usr/bin/env bash
# A/B of two bench_soft binaries on a noisy machine: ROUNDS rounds, each running A then B on one
# scene (bench_soft --cycles 4 --repeats 5) and keeping each run's minimum CPU ns per grain-step
# (noise only adds time, so the minimum is the run's least disturbed repeat).  Prints both lists,
# their minima and medians, and the median of the rounds' ratios B/A (a ratio within a round sees
# the machine in one state).
#   bench/ab_soft.sh OLD_BENCH NEW_BENCH [ROUNDS=8] [H,S=12,20]
# e.g. keep the starting build's binary (cp build/release/bench_soft /tmp/bench_soft_old), change
# the code, rebuild, then: bench/ab_soft.sh /tmp/bench_soft_old build/release/bench_soft 8 12,20
set -euo pipefail
A=$1; B=$2; ROUNDS=${3:-8}; SCENE=${4:-12,20}
min_ns() {   # the "[min," column of bench_soft's table row
    "$1" --scene "$SCENE" --cycles 4 --repeats 5 2>&1 | tail -1 | awk '{gsub(/\[|,/, " "); print $5}'
}
for _ in $(seq "$ROUNDS"); do
    echo "$(min_ns "$A") $(min_ns "$B")"
done | python3 -c '
import statistics as st, sys
rows = [tuple(map(float, line.split())) for line in sys.stdin if line.strip()]
a = [r[0] for r in rows]; b = [r[1] for r in rows]
print("A minima", a); print("B minima", b)
print("min A %.1f  min B %.1f  median A %.1f  median B %.1f  median ratio B/A %.3f"
      % (min(a), min(b), st.median(a), st.median(b), st.median([y / x for x, y in rows])))
'
