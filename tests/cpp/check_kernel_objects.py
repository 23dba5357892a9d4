"""The kernels built once per instruction set define nothing outside their own namespace.

An inline function or template instantiated in such an object (Eigen's, the standard library's)
is a weak symbol the linker may keep for the whole library: a copy compiled for AVX-512 would
then run on a CPU without it. In the build's own namespace (kernel_avx2, ...) nothing else can
define the same name. Nor may such an object run code when the library loads.

Usage: check_kernel_objects.py NM READELF ISA=OBJECT[,ISA=OBJECT...]... (CMake passes each
kernel build's objects).
"""
import subprocess
import sys


def offending(nm: str, readelf: str, isa: str, obj: str) -> list[str]:
    out = subprocess.run([nm, "--defined-only", "--demangle", obj], capture_output=True, text=True, check=True).stdout
    bad = []
    for line in out.splitlines():
        parts = line.split(maxsplit=2)
        if len(parts) < 3:
            continue
        kind, name = parts[1], parts[2]
        if kind.islower() and kind not in "uvw":  # local to the object
            continue
        # The AMX build's entry points live in drape::amx, which the core's own code also sees:
        # there only its functions (strong text symbols), nothing inline that could be shared.
        ours = f"::kernel_{isa}::" in name or name.startswith(f"kernel_{isa}::") or (
            isa == "amx" and name.startswith("drape::amx::") and kind == "T")
        if not ours:
            bad.append(f"{kind} {name}")
    # Code run when the library loads (a dynamic initializer) runs on every CPU.
    sections = subprocess.run([readelf, "-S", "-W", obj], capture_output=True, text=True, check=True).stdout
    bad += [f"section {s}" for s in (".init_array", ".ctors") if s in sections]
    return bad


def main() -> int:
    nm, readelf = sys.argv[1], sys.argv[2]
    pairs = [p for arg in sys.argv[3:] for p in arg.split(",") if p]
    failed = False
    for pair in pairs:
        isa, obj = pair.split("=", 1)
        for symbol in offending(nm, readelf, isa, obj):
            print(f"{obj} ({isa}): defines {symbol}")
            failed = True
    print(f"{len(pairs)} kernel objects checked")
    return 1 if failed or not pairs else 0


if __name__ == "__main__":
    sys.exit(main())
