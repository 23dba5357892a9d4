"""The CPU check made before the compiled core loads: the core is built for x86-64-v2, and on an
older CPU its first such instruction would kill the process with no message."""
import os
import platform

# x86-64-v2 as /proc/cpuinfo names its features: CMPXCHG16B, LAHF/SAHF, POPCNT, SSE3, SSSE3,
# SSE4.1, SSE4.2.
X86_64_V2 = ("cx16", "lahf_lm", "popcnt", "pni", "ssse3", "sse4_1", "sse4_2")


def missing_x86_64_v2(cpuinfo: str) -> list[str]:
    """The x86-64-v2 features the first CPU listed in `cpuinfo` (/proc/cpuinfo's text) lacks."""
    for line in cpuinfo.splitlines():
        if line.startswith("flags"):
            flags = set(line.split(":", 1)[1].split())
            return [f for f in X86_64_V2 if f not in flags]
    return []  # no flags line: nothing to tell


def check_cpu() -> None:
    """Raises ImportError naming what an x86-64 CPU older than x86-64-v2 lacks (Linux only:
    elsewhere, or where /proc/cpuinfo cannot be read, nothing is checked). Some virtual machines'
    CPU models hide features their host has: DRAPE_SKIP_CPU_CHECK=1 skips the check."""
    if platform.machine() not in ("x86_64", "AMD64") or os.environ.get("DRAPE_SKIP_CPU_CHECK") == "1":
        return
    try:
        with open("/proc/cpuinfo") as f:
            missing = missing_x86_64_v2(f.read())
    except OSError:
        return
    if missing:
        raise ImportError("Drape's compiled core needs an x86-64-v2 CPU (Intel from 2008, AMD from 2011); "
                          f"this one lacks {', '.join(missing)} (a virtual machine's CPU model may hide them: "
                          "DRAPE_SKIP_CPU_CHECK=1 skips this check)")
