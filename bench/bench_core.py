"""Benchmark of the tick: the runtime core alone, then core + animation system.

    make bench        # or: .venv/bin/python bench/bench_core.py

Core: agent update, modulation, sampling, scheduling (no joints, no trace). Full:
the same plus the animation system (walking style, leg IK, action motions with arm IK,
blending, limits) producing all 88 joint targets. Per crowd size: microseconds per
tick, ticks per second, agent-ticks per second, and the peak memory the run allocated
(tracemalloc, in a separate pass so it does not slow the timing).
Aims: core, one agent's tick under 30 us and 10,000 agents at 200 ticks/s or more;
full, one agent under 300 us and 10,000 agents at 30 ticks/s or more; linear in agents.
"""

from __future__ import annotations

import os
import time
import tracemalloc

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, as the aims are stated
os.environ.setdefault("OMP_NUM_THREADS", "1")

from runtime import build  # noqa: E402

CORE_SIZES = {1: 20000, 100: 5000, 10_000: 400, 100_000: 40}  # agents -> ticks timed
FULL_SIZES = {1: 2000, 100: 300, 10_000: 10}
WARMUP_TICKS = 30  # let queues fill to their steady state first (rates are per second)


def time_ticks(n_agents: int, ticks: int, animated: bool) -> float:
    rt = build("random", n_agents, seed=1, rate_hz=30.0, animate=animated, backend=None)
    for _ in range(WARMUP_TICKS * 10):
        rt.tick()
    start = time.perf_counter()
    for _ in range(ticks):
        rt.tick()
    return (time.perf_counter() - start) / ticks


def peak_bytes(n_agents: int, ticks: int, animated: bool) -> int:
    tracemalloc.start()
    rt = build("random", n_agents, seed=1, rate_hz=30.0, animate=animated, backend=None)
    for _ in range(min(ticks, 30)):
        rt.tick()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def main() -> None:
    for title, sizes, animated in (("core tick", CORE_SIZES, False), ("full tick: core + animation", FULL_SIZES, True)):
        print(title)
        print(f"{'agents':>8}{'us/tick':>12}{'ticks/s':>12}{'agent-ticks/s':>16}{'us/agent-tick':>15}{'peak MiB':>10}")
        for n, ticks in sizes.items():
            s = time_ticks(n, ticks, animated)
            mib = peak_bytes(n, ticks, animated) / 2**20
            print(f"{n:>8}{s * 1e6:>12.1f}{1 / s:>12.0f}{n / s:>16.3g}{s * 1e6 / n:>15.3f}{mib:>10.1f}", flush=True)


if __name__ == "__main__":
    main()
