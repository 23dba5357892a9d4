"""The benchmarks' timer: the best of a few runs after a warm-up, so one slow spell of a shared
machine does not count. Imports nothing heavy (the decoder benchmark's workers measure memory)."""
import time


def best_time(fn, repeats: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best
