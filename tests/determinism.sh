#!/usr/bin/env bash
# Determinism by hash: every (mesh, mode) compiles to the same bytes for every thread count (and
# wide nodes built in chunks, as under --memory-limit, to the same bytes as built whole), and
# to the SHA-256 recorded in tests/determinism.sha256 (so also on every run and every machine
# that runs CI). A change to the compiler's output must update that file on purpose:
#   tests/determinism.sh QBVH16 CGAL_MESH_DIR WORK_DIR --update
set -euo pipefail
qbvh16=$1 meshes=$2 work=$3 update=${4:-}
here=$(cd "$(dirname "$0")" && pwd)
golden=$here/determinism.sha256
mkdir -p "$work"
actual=$work/determinism.sha256
: > "$actual"
status=0
for mesh in armadillo bunny00 refined_elephant fandisk_large ChineseDragon-10kv; do
  # watertight on pairs (1.2), on wide nodes (1.3), and on wide nodes with clustered leaves (1.4)
  for mode in paper watertight float wide clusters; do
    first=
    options=(--mode "$mode")
    [ "$mode" = watertight ] && options=(--mode watertight --nodes pairs)
    [ "$mode" = wide ] && options=(--mode watertight --nodes wide)
    [ "$mode" = clusters ] && options=(--mode watertight --nodes wide --leaves clusters)
    runs=(1 2 5)
    # Wide nodes also built in chunks of 700 primitives (the memory limit's way): the same bytes.
    [ "$mode" = wide ] || [ "$mode" = clusters ] && runs+=(chunked)
    for threads in "${runs[@]}"; do
      out=$work/$mesh.$mode.t$threads.qbvh16
      if [ "$threads" = chunked ]; then
        "$qbvh16" -q compile "$meshes/$mesh.off" -o "$out" "${options[@]}" --threads 2 --build-chunk 700
      else
        "$qbvh16" -q compile "$meshes/$mesh.off" -o "$out" "${options[@]}" --threads "$threads"
      fi
      hash=$(sha256sum "$out" | cut -d' ' -f1)
      rm -f "$out"
      if [ -z "$first" ]; then
        first=$hash
        echo "$hash  $mesh.$mode" >> "$actual"
      elif [ "$hash" != "$first" ]; then
        echo "FAIL: $mesh --mode $mode, run $threads, gives $hash, --threads 1 gave $first" >&2
        status=1
      fi
    done
  done
done
if [ "$update" = --update ]; then
  cp "$actual" "$golden"
  echo "updated $golden"
  exit $status
fi
if ! diff -u "$golden" "$actual" >&2; then
  echo "FAIL: the output bytes differ from tests/determinism.sha256 (above: - recorded, + now)." >&2
  echo "If the compiler's output changed on purpose, run: tests/determinism.sh $qbvh16 $meshes $work --update" >&2
  status=1
fi
exit $status
