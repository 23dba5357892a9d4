#include "drape/common/isa.hpp"

#include <atomic>
#include <cstdlib>
#include <fstream>

#include "drape/error.hpp"

#if defined(__x86_64__) && defined(__linux__)
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace drape {
namespace {

constexpr const char* kNames[] = {"portable", "avx2", "avx512", "amx"};

Isa detect() {
#if defined(__x86_64__)
  // Each path's kernels are built for a whole level (-march=x86-64-v3, -v4), so the CPU must
  // have all of it: the compiler may use BMI2 or MOVBE wherever it sees fit.
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("x86-64-v3")) return Isa::kPortable;
  if (!__builtin_cpu_supports("x86-64-v4")) return Isa::kAvx2;
#if defined(__linux__)
  // Linux hands out AMX's tile state only on request; it refuses where the CPU has no AMX.
  constexpr long kArchReqXcompPerm = 0x1023, kXfeatureXtiledata = 18;
  if (__builtin_cpu_supports("amx-bf16") && __builtin_cpu_supports("avx512bf16") &&
      syscall(SYS_arch_prctl, kArchReqXcompPerm, kXfeatureXtiledata) == 0)
    return Isa::kAmx;
#endif
  return Isa::kAvx512;
#else
  return Isa::kPortable;
#endif
}

std::atomic<int> forced{-1};

}  // namespace

const char* isa_name(Isa isa) { return kNames[int(isa)]; }

Isa isa_from_name(const std::string& name) {
  for (int i = 0; i < 4; ++i)
    if (name == kNames[i]) return Isa(i);
  throw Error("instruction-set path '" + name + "' is none of portable, avx2, avx512, amx");
}

Isa cpu_isa() {
  static const Isa isa = detect();
  return isa;
}

Isa force_isa(Isa isa) {
  if (isa > cpu_isa())
    throw Error(std::string("this CPU cannot run the ") + isa_name(isa) + " path (it has " + isa_name(cpu_isa()) + ")");
  const Isa before = active_isa();
  forced = int(isa);
  return before;
}

Isa active_isa() {
  if (const int f = forced.load(); f >= 0) return Isa(f);
  static const Isa from_environment = [] {
    const char* asked = std::getenv("DRAPE_ISA");
    if (!asked || !*asked) return cpu_isa();
    const Isa isa = isa_from_name(asked);
    if (isa > cpu_isa())
      throw Error(std::string("DRAPE_ISA=") + asked + ": this CPU cannot run that path (it has " +
                  isa_name(cpu_isa()) + ")");
    return isa;
  }();
  return from_environment;
}

Isa active_isa_or_portable() noexcept {
  try {
    return active_isa();
  } catch (...) {
    return Isa::kPortable;
  }
}

std::string cpu_model() {
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);)
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? "" : line.substr(line.find_first_not_of(" \t", colon + 1));
    }
  return "";
}

}  // namespace drape
