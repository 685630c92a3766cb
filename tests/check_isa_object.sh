#!/usr/bin/env bash
# check_isa_object.sh OBJECT...: each object of the CPU runtime's per-instruction-set ray loop
# (runtime-cpu/src/trace_batch.cpp) defines exactly its two entry points (one-level and
# instanced scenes) as functions others can link to, and no weak (inline or template) function: a weak copy built for AVX2 could be
# the one the linker keeps for every object's call, and fault on a processor without AVX2.
# Weak data is harmless and allowed: it holds no instructions. Builds with position-independent
# unwind tables (the sanitizer build among them) emit DW.ref.__gxx_personality_v0, a weak
# pointer to the C++ personality routine, in every object that can throw.
set -euo pipefail
status=0
for object in "$@"; do
  symbols=$(nm -C --defined-only "$object")
  # W, w: weak functions (code). V, v are weak objects (data), i an indirect function.
  weak=$(awk '$2 ~ /^[Wwi]$/' <<<"$symbols")
  global=$(awk '$2 == "T"' <<<"$symbols")
  if [ -n "$weak" ]; then
    echo "$object: weak definitions (inline functions compiled for its instruction set):"
    echo "$weak" | head -20
    status=1
  fi
  if [ "$(wc -l <<<"$global")" != 2 ] || ! grep -q "qbvh16::cpu::trace_batch_" <<<"$global" ||
     ! grep -q "qbvh16::cpu::trace_instances_batch_" <<<"$global"; then
    echo "$object: expected two global functions, trace_batch_<isa> and trace_instances_batch_<isa>; found:"
    echo "$global"
    status=1
  fi
done
[ "$status" = 0 ] && echo "check_isa_object: $# objects define only their entry points"
exit "$status"
