#pragma once
// Run-time choice of the hand-vectorised AVX2 + FMA loops of the details module (internal). Only
// GCC on x86-64 builds them (function-level target attributes); elsewhere the plain loops run.

#if defined(__GNUC__) && defined(__x86_64__) && !defined(__clang__)
namespace mirrorcap {
// True when this CPU runs AVX2 and FMA instructions (asked once).
inline bool HasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}
}  // namespace mirrorcap
#endif
