"""The kernels built once per instruction set define nothing outside their own namespace.

An inline function or template instantiated in such an object (Eigen's, the standard library's)
is a weak symbol the linker may keep for the whole library: a copy compiled for AVX-512 would
then run on a CPU without it. In the build's own namespace (kernel_avx2, ...) nothing else can
define the same name. Usage: check_kernel_objects.py NM ISA=OBJECT[,ISA=OBJECT...]... (CMake passes each
kernel build's objects).
"""
import subprocess
import sys


def offending(nm: str, isa: str, obj: str) -> list[str]:
    out = subprocess.run([nm, "--defined-only", "--demangle", obj], capture_output=True, text=True, check=True).stdout
    own = [f"kernel_{isa}::"] + (["drape::amx::"] if isa == "amx" else [])
    bad = []
    for line in out.splitlines():
        parts = line.split(maxsplit=2)
        if len(parts) < 3:
            continue
        kind, name = parts[1], parts[2]
        if kind.islower() and kind not in "uvw":  # local to the object
            continue
        if not any(name.startswith(o) or f"::{o}" in name for o in own):
            bad.append(f"{kind} {name}")
    return bad


def main() -> int:
    nm = sys.argv[1]
    pairs = [p for arg in sys.argv[2:] for p in arg.split(",") if p]
    failed = False
    for pair in pairs:
        isa, obj = pair.split("=", 1)
        for symbol in offending(nm, isa, obj):
            print(f"{obj} ({isa}): defines {symbol}")
            failed = True
    print(f"{len(pairs)} kernel objects checked")
    return 1 if failed or not pairs else 0


if __name__ == "__main__":
    sys.exit(main())
