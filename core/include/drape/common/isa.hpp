#pragma once
// The instruction-set paths of Drape's dispatched kernels, which one this CPU can run, and which
// one the process uses: the best the CPU offers, or a lower one that DRAPE_ISA
// (portable|avx2|avx512|amx) or force_isa asks for, so every path can be tested and measured on
// one machine. The rest of the core is compiled for the build's target (DRAPE_ARCH).
#include <string>

namespace drape {

enum class Isa { kPortable = 0, kAvx2 = 1, kAvx512 = 2, kAmx = 3 };

const char* isa_name(Isa isa);
// Throws drape::Error listing the names.
Isa isa_from_name(const std::string& name);
// The best path this CPU allows: x86-64-v3 (AVX2, FMA, BMI2...); x86-64-v4 (AVX-512 F, CD, BW,
// DQ and VL); AMX where, on top of those, the CPU has AMX-BF16 and AVX512-BF16 and Linux grants
// the tile state. The portable path needs x86-64-v2 (SSE4.2), as the rest of any Drape build does.
Isa cpu_isa();
// cpu_isa(), or the path DRAPE_ISA names when it is set (read once; an unknown name or a path
// this CPU lacks is an Error at first use).
Isa active_isa();
// For tests and benchmarks, not while kernels run: use `isa` from now on and return the path
// used before; throws drape::Error when this CPU lacks it.
Isa force_isa(Isa isa);
// The path a kernel built for paths up to `best` runs: the lower of the two.
inline Isa kernel_isa(Isa best) { return active_isa() < best ? active_isa() : best; }
// active_isa(), or the portable path where DRAPE_ISA names a bad one: for worker threads, which
// must not throw (rollout() reports a bad DRAPE_ISA on the calling thread).
Isa active_isa_or_portable() noexcept;
// A dispatched kernel's table for `isa`: the best build at or below it (avx2 and avx512 null
// where this build has none), and in `built` which that is.
template <class Table>
const Table& table_for(Isa isa, const Table& portable, const Table* avx2, const Table* avx512, Isa* built = nullptr) {
  Isa got = Isa::kPortable;
  const Table* table = &portable;
  if (avx512 && isa >= Isa::kAvx512)
    got = Isa::kAvx512, table = avx512;
  else if (avx2 && isa >= Isa::kAvx2)
    got = Isa::kAvx2, table = avx2;
  if (built) *built = got;
  return *table;
}
// table_for's avx2 and avx512 arguments in the core's own sources: the tables `name` of the
// namespaces kernel_avx2 and kernel_avx512 (under `scope`, which may be empty) where the core
// builds them (x86-64, DRAPE_X86_KERNELS), null elsewhere.
#ifdef DRAPE_X86_KERNELS
#define DRAPE_WIDER_KERNELS(scope, name) &scope kernel_avx2::name, &scope kernel_avx512::name
#else
#define DRAPE_WIDER_KERNELS(scope, name) nullptr, nullptr
#endif
// The name of the path that a kernel table's chooser (table_for's callers) picks for active_isa().
template <class Table>
const char* path_chosen(const Table& (*kernels)(Isa isa, Isa* built)) {
  Isa built;
  kernels(active_isa(), &built);
  return isa_name(built);
}
// The CPU's model name, as the OS reports it ("" where it does not).
std::string cpu_model();

}  // namespace drape
