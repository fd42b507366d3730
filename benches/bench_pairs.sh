#!/usr/bin/env bash
# Compares two gradbed binaries' `gradbed bench` wall time on a noisy machine: PAIRS
# adjacent pairs of runs (the order alternating), each run the best of 3 drives, and
# the median of the pairs' ratios B/A with its quartiles. Slow drifts of the machine's
# speed (a shared host) cancel within a pair. docs/performance.md quotes its figures.
#
#   benches/bench_pairs.sh 20 /tmp/gradbed-before target/release/gradbed
set -euo pipefail
if [ $# -ne 3 ]; then
  echo "usage: $0 PAIRS BINARY_A BINARY_B" >&2
  exit 2
fi
pairs=$1 a_bin=$2 b_bin=$3
best() { "$1" bench --repeats 3 2>&1 | grep -o 'best [0-9]*x' | grep -o '[0-9]*'; }
ratios=()
sum_a=0 sum_b=0
for ((r = 1; r <= pairs; r++)); do
  if ((r % 2)); then a=$(best "$a_bin"); b=$(best "$b_bin"); else b=$(best "$b_bin"); a=$(best "$a_bin"); fi
  ratios+=("$(awk -v a="$a" -v b="$b" 'BEGIN { printf "%.4f", b / a }')")
  sum_a=$((sum_a + a)) sum_b=$((sum_b + b))
done
printf '%s\n' "${ratios[@]}" | sort -n | awk -v n="$pairs" -v sa="$sum_a" -v sb="$sum_b" '
  { r[NR] = $1 }
  END {
    printf "B/A: median %.4f, quartiles %.4f %.4f (%d pairs); mean best A %.0fx, B %.0fx\n",
      r[int((NR + 1) / 2)], r[int(NR / 4) + 1], r[int(3 * NR / 4)], n, sa / n, sb / n
  }'
