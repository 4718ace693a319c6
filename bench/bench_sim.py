"""Benchmark of the simulated puppet: simulated seconds per wall second, and rendering frames per second.

    make bench        # or: .venv/bin/python bench/bench_sim.py

Simulation: the whole tick (runtime + animation + the sim backend: set_root, write,
physics, read, slip) for 1 and 10 walking puppets at 30 Hz control, no rendering, at the
puppet's default 240 Hz physics and at the lower rates a scene may choose (the sidewalk
uses 120 Hz); the stance-foot slip measured in the same run is printed beside. Rendering:
ER_TINY_RENDERER frames of the sidewalk scene with 6 pedestrians, at 320x240 and 640x480.
Aims: one puppet at 5x real time or faster including the runtime; 10 puppets at real time
or faster. The bare physics step is timed too: it bounds what any runtime can reach.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported (pybullet imports it too)
import pybullet as pb  # noqa: E402

from runtime import build  # noqa: E402
from sim.render import Renderer  # noqa: E402

SIM_SECONDS = {1: 10.0, 10: 3.0}   # puppets -> simulated seconds timed
PHYSICS_HZ = (240, 120, 60)
WARMUP_TICKS = 15
FRAMES = 20


def simulated_per_wall(n: int, physics_hz: float, seconds: float) -> tuple[float, str]:
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene="sidewalk")
    backend = rt.backend
    backend.physics_hz = physics_hz
    rt.open()
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        ticks = int(round(seconds / rt.period_s))
        start = time.perf_counter()
        for _ in range(ticks):
            rt.tick()
        wall = time.perf_counter() - start
        slip = backend.slip()
    finally:
        rt.close()
    return ticks * rt.period_s / wall, f"{1000 * slip.mean_m_s:.1f} mm/s"


def physics_step_s(n: int, steps: int = 400) -> float:
    """Wall time of one bare pybullet step for n puppets holding a walking pose (no runtime, no Python
    per step): the ceiling every simulated-seconds figure above sits under."""
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene="sidewalk").open()
    backend = rt.backend
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        start = time.perf_counter()
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=backend.client)
        return (time.perf_counter() - start) / steps
    finally:
        rt.close()


def frames_per_second(size_px: tuple[int, int]) -> float:
    rt = build("neutral", 6, seed=1, rate_hz=30.0, backend="sim", scene="sidewalk").open()
    backend = rt.backend
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        renderer = Renderer(backend, size_px, rt.agents.presets)
        renderer.frame()
        start = time.perf_counter()
        for _ in range(FRAMES):
            renderer.frame(1 / 15)
        return FRAMES / (time.perf_counter() - start)
    finally:
        rt.close()


def main() -> None:
    print("simulation: runtime + animation + physics, 30 Hz control, no rendering")
    print(f"{'puppets':>8}{'physics Hz':>12}{'sim s / wall s':>16}{'stance-foot slip':>18}")
    for n, seconds in SIM_SECONDS.items():
        for hz in PHYSICS_HZ:
            speed, slip = simulated_per_wall(n, hz, seconds)
            print(f"{n:>8}{hz:>12}{speed:>16.2f}{slip:>18}", flush=True)
    print("physics alone: one pybullet step (88 POSITION_CONTROL motors per puppet)")
    for n in (1, 10):
        step = physics_step_s(n)
        print(f"{n:>8} puppet(s): {step * 1e6:8.0f} us per step; at 240 Hz at most "
              f"{1 / (240 * step):.2f} simulated s per wall s before any runtime work", flush=True)
    print("rendering: ER_TINY_RENDERER, sidewalk scene, 6 pedestrians")
    print(f"{'size':>10}{'frames/s':>10}")
    for size in ((320, 240), (640, 480)):
        print(f"{size[0]}x{size[1]:<4}{frames_per_second(size):>10.1f}", flush=True)


if __name__ == "__main__":
    main()
