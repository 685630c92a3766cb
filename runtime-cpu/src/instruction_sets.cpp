// instruction_sets.cpp - which of the ray loops of trace_batch.h this processor runs.
#include <cstdlib>
#include <cstring>

#include "trace_batch.h"

namespace qbvh16::cpu {

int available_instruction_sets(InstructionSet out[2]) {
  int n = 0;
  out[n++] = InstructionSet{"sse2", trace_batch_sse2, trace_instances_batch_sse2};
#if defined(QBVH16_HAVE_AVX2_BATCH)
  // libgcc's check covers the operating system's support of the 256-bit registers (XGETBV).
  if (__builtin_cpu_supports("avx2")) out[n++] = InstructionSet{"avx2", trace_batch_avx2, trace_instances_batch_avx2};
#endif
  return n;
}

InstructionSet chosen_instruction_set() {
  InstructionSet sets[2];
  const int n = available_instruction_sets(sets);
  if (const char* wanted = std::getenv("QBVH16_CPU_ISA"))
    for (int i = 0; i < n; ++i)
      if (std::strcmp(sets[i].name, wanted) == 0) return sets[i];
  return sets[n - 1];
}

}  // namespace qbvh16::cpu
