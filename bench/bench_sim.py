"""Benchmark of the simulated puppet: simulated seconds per wall second, and rendering frames per second.

    make bench        # or: .venv/bin/python bench/bench_sim.py

Simulation: the whole tick (runtime + animation + the sim backend: set_root, write,
physics, read, slip) for 1 and 10 walking puppets at 30 Hz control, no rendering, at the
puppet's default 240 Hz physics and at the lower rates a scene may choose (the sidewalk
uses 120 Hz); the stance-foot slip measured in the same run is printed beside. Rendering:
ER_TINY_RENDERER frames of the sidewalk scene with 6 pedestrians, at 320x240 and 640x480.
Aims: one puppet at 5x real time or faster including the runtime; 10 puppets at real time
or faster. The bare physics step is timed too: it bounds what any runtime can reach; and so
is one step of plain revolute chains of 22, 44 and 88 DOFs, each joint with a POSITION_CONTROL
motor, built in a DIRECT client with the puppet's solver, to show how a step's cost grows
with the number of motors.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported (pybullet imports it too)
import pybullet as pb  # noqa: E402

from runtime import build  # noqa: E402
from sim.backend import _quiet  # noqa: E402  (pybullet announces a solver switch on stdout)
from sim.render import Renderer  # noqa: E402

SIM_SECONDS = {1: 10.0, 10: 3.0}   # puppets -> simulated seconds timed
PHYSICS_HZ = (240, 120, 60)
WARMUP_TICKS = 15
FRAMES = 20
CHAIN_DOFS = (22, 44, 88)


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


def chain_step_s(n_dofs: int, steps: int = 200, repeats: int = 5) -> float:
    """Wall time of one pybullet step of a plain chain of n_dofs revolute joints (axes x, y, z in turn, 5 cm
    links of 0.3 kg, fixed base, no collisions), each held by a POSITION_CONTROL motor, under gravity, with
    the Dantzig solver the puppet uses (sim/backend.py). The best of ``repeats`` runs of ``steps`` steps,
    as timeit advises: what other work on the machine adds is not the step's cost."""
    client = pb.connect(pb.DIRECT)
    try:
        pb.setTimeStep(1.0 / 240, physicsClientId=client)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
        with _quiet():
            pb.setPhysicsEngineParameter(constraintSolverType=pb.CONSTRAINT_SOLVER_LCP_DANTZIG,
                                         physicsClientId=client)
        link = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.01, 0.01, 0.025], physicsClientId=client)
        body = pb.createMultiBody(
            baseMass=0.0, basePosition=[0.0, 0.0, 1.0],
            linkMasses=[0.3] * n_dofs, linkCollisionShapeIndices=[link] * n_dofs,
            linkVisualShapeIndices=[-1] * n_dofs, linkPositions=[[0.0, 0.0, 0.05]] * n_dofs,
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_dofs, linkInertialFramePositions=[[0.0, 0.0, 0.0]] * n_dofs,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n_dofs,
            linkParentIndices=list(range(n_dofs)),  # link k hangs from link k - 1 (0: the base)
            linkJointTypes=[pb.JOINT_REVOLUTE] * n_dofs,
            linkJointAxis=[[1.0 * (k % 3 == 0), 1.0 * (k % 3 == 1), 1.0 * (k % 3 == 2)] for k in range(n_dofs)],
            physicsClientId=client)
        for index in range(-1, n_dofs):
            pb.setCollisionFilterGroupMask(body, index, 0, 0, physicsClientId=client)
        pb.setJointMotorControlArray(body, list(range(n_dofs)), pb.POSITION_CONTROL,
                                     targetPositions=[0.1] * n_dofs, forces=[20.0] * n_dofs, physicsClientId=client)
        for _ in range(WARMUP_TICKS):
            pb.stepSimulation(physicsClientId=client)
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(steps):
                pb.stepSimulation(physicsClientId=client)
            best = min(best, (time.perf_counter() - start) / steps)
        return best
    finally:
        pb.disconnect(client)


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
    print("plain chains: one pybullet step, every revolute joint with a POSITION_CONTROL motor")
    first = None
    for n in CHAIN_DOFS:
        step = chain_step_s(n)
        first = first or (n, step)
        print(f"{n:>8} DOFs: {step * 1e6:8.0f} us per step  ({step / first[1]:5.1f}x the {first[0]}-DOF chain; "
              f"DOFs squared: {(n / first[0]) ** 2:4.0f}x)", flush=True)
    print("rendering: ER_TINY_RENDERER, sidewalk scene, 6 pedestrians")
    print(f"{'size':>10}{'frames/s':>10}")
    for size in ((320, 240), (640, 480)):
        print(f"{size[0]}x{size[1]:<4}{frames_per_second(size):>10.1f}", flush=True)


if __name__ == "__main__":
    main()
