#!/usr/bin/env bash
# before_after.sh BEFORE/qbvh16 AFTER/qbvh16 MESH [SUBDIVIDE] - CPU trace speed of two builds of
# the program, side by side in one run: each mode compiled once (by AFTER; the file format is
# the same), the same rays for both, runs alternating before/after, the median of REPEATS
# (default 5) each. Prints one line per mode and ray kind: Mrays/s before, after, and the ratio.
# Environment: REPEATS, THREADS (default 2), WORK (default a temporary folder; reused files are
# kept), MODES (default "watertight paper float"; also "wide"),
# KINDS (default "camera diffuse shadow").
set -euo pipefail
before=$1 after=$2 mesh=$3 levels=${4:-0}
repeats=${REPEATS:-5} threads=${THREADS:-2}
work=${WORK:-$(mktemp -d)}
mkdir -p "$work"
mrays() {  # program file rays [--any-hit]: Mrays/s as the program reports it
  "$1" trace "$2" --rays "$3" --out "$work/hits.npy" --threads "$threads" ${4:+"$4"} 2>&1 |
    sed -n 's/.* \([0-9.]*\) Mrays\/s$/\1/p'
}
median() { sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }
printf "%-11s %-8s %10s %10s %7s\n" mode rays before after ratio
for mode in ${MODES:-watertight paper float}; do
  file="$work/scene-$mode.qbvh16"
  # Node pairs, which both programs read (an "after" from format 1.3 on writes wide nodes by default);
  # mode "wide" is watertight mode on wide nodes (format 1.3: both programs must be from 1.3 on).
  if [ "$mode" = wide ]; then
    args=(--mode watertight --nodes wide)
  else
    args=(--mode "$mode"); "$after" compile --help | grep -q -- --nodes && args+=(--nodes pairs)
  fi
  [ -f "$file" ] || "$after" compile "$mesh" -o "$file" "${args[@]}" --subdivide "$levels" -q
  for kind in ${KINDS:-camera diffuse shadow}; do
    rays="$work/rays-$kind.npy"
    [ -f "$rays" ] || "$after" rays "$file" --kind "$kind" --count 1000000 -o "$rays" -q
    any=""; [ "$kind" = shadow ] && any=--any-hit
    b=() a=()
    for ((i = 0; i < repeats; ++i)); do
      b+=("$(mrays "$before" "$file" "$rays" $any)")
      a+=("$(mrays "$after" "$file" "$rays" $any)")
    done
    mb=$(printf '%s\n' "${b[@]}" | median) ma=$(printf '%s\n' "${a[@]}" | median)
    printf "%-11s %-8s %10.2f %10.2f %7.3f\n" "$mode" "$kind" "$mb" "$ma" "$(awk -v a="$ma" -v b="$mb" 'BEGIN {print a / b}')"
  done
done
