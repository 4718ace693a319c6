"""Benchmark of the simulated puppet: simulated seconds per wall second, and rendering frames per second.

    make bench        # or: .venv/bin/python bench/bench_sim.py   (also: amble bench sim)

Simulation: the whole tick (runtime + animation + the sim backend: set_root, write,
physics, read, slip) of walking puppets on the sidewalk at 30 Hz control, no rendering;
the stance-foot slip measured in the simulator in the same run (``SimBackend.slip()``)
is printed beside. The puppet is the reduced body (configs/bodies/puppet_reduced.yaml,
46 DOFs) unless the row says ``puppet`` (the full 88-DOF skeleton). Aims (issue 13): one
puppet at 240 Hz physics at 5x real time or faster; ten at the sidewalk's physics rate
(``physics_hz`` of configs/scenes/sidewalk.yaml) at real time or faster with the stance
foot sliding 10 mm/s or less. Then the curve for 1, 10, 20 and 40 puppets at that rate,
and ten at other physics rates (what the sidewalk's rate was chosen from).

The bare physics step is timed too (best of five runs, as timeit advises: what other work
on the machine adds is not the step's cost): it bounds what any runtime can reach. Beside
it, the step of the scenery alone (visual-only bodies, no puppet), and one step of plain
revolute chains of 22, 44 and 88 DOFs, each joint with a POSITION_CONTROL motor, built in
a DIRECT client with the puppet's solver, to show how a step's cost grows with the number
of motors. Forty pedestrians, all physical, 6 physical and 34 posed kinematically
(``SimBackend(physical=6)``), or all kinematic: the step, simulated seconds per wall second
without and with a 640x480 video rendered at the camera's 15 frames/s, and beside them the
step of the way kinematic pedestrians were not built (puppets with their motors off).
Rendering: ER_TINY_RENDERER frames of the sidewalk scene with 6 and 40 pedestrians, at
320x240 and 640x480.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy is imported (pybullet imports it too)
import numpy as np  # noqa: E402
import pybullet as pb  # noqa: E402

from runtime import build  # noqa: E402
from sim.backend import SimBackend, Slip, _quiet  # noqa: E402  (_quiet: pybullet announces a solver switch)
from sim.render import Renderer  # noqa: E402
from sim.scene import build as build_scenery, load_scene  # noqa: E402

SCENE = "sidewalk"
REDUCED, FULL = "puppet_reduced", "puppet"
SIM_SECONDS = {1: 10.0, 10: 3.0, 20: 3.0, 40: 2.0}  # puppets -> simulated seconds timed
OTHER_RATES_HZ = (30, 60, 120, 240)                # ten puppets at each
WARMUP_TICKS = 15
FRAMES = 10
REPEATS = 5
CHAIN_DOFS = (22, 44, 88)
AIM_ONE, AIM_TEN, AIM_SLIP_M_S = 5.0, 1.0, 0.010


def simulated_per_wall(n: int, physics_hz: float, seconds: float, body: str = REDUCED, physical: int | None = None,
                       video_px: tuple[int, int] | None = None) -> tuple[float, Slip]:
    """Simulated seconds per wall second of n walking puppets (the first ``physical`` simulated, the others posed
    kinematically; None: all simulated), and their stance-foot slip. With ``video_px``, a frame of that size is
    rendered at the scene camera's rate as well, as ``amble run --render`` does."""
    speed, slip, _ = _walk(n, physics_hz, seconds, body, physical, video_px)
    return speed, slip


def arm_lag_rad(physics_hz: float, seconds: float = 3.0) -> float:
    """How far the arms trail their targets (99th percentile of |measured - mapped target| over the arm joints of
    ten walking puppets, each tick, rad): what a lower physics rate costs beside the slip."""
    return _walk(10, physics_hz, seconds, REDUCED, None, None)[2]


def _walk(n: int, physics_hz: float, seconds: float, body: str, physical: int | None,
          video_px: tuple[int, int] | None) -> tuple[float, Slip, float]:
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene=SCENE, body=body, physical=physical)
    backend = rt.backend
    backend.physics_hz = physics_hz
    rt.open()
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        renderer = Renderer(backend, video_px, rt.agents.presets) if video_px else None
        every = int(round(1 / (backend.scene.camera.fps * rt.period_s)))  # ticks per video frame
        mapping = backend.puppet.map(rt.joint_names)
        arms = [j for j, spec in enumerate(backend.joints)
                if spec.name[2:].startswith(("clavicle", "shoulder", "elbow", "wrist"))]
        lags = []
        ticks = int(round(seconds / rt.period_s))
        start = time.perf_counter()
        for k in range(ticks):
            rt.tick()
            if renderer is not None and k % every == 0:
                renderer.frame(every * rt.period_s)
            lags.append(np.abs(rt.measured_rad - mapping(rt.targets_rad))[:, arms])
        wall = time.perf_counter() - start  # the lag's arithmetic is in it: microseconds a tick
        slip = backend.slip()
    finally:
        rt.close()
    return ticks * rt.period_s / wall, slip, float(np.percentile(np.concatenate(lags), 99))


def physics_step_s(n: int, body: str = REDUCED, physical: int | None = None, steps: int = 200) -> float:
    """Wall time of one bare pybullet step for n puppets holding a walking pose (no runtime, no Python
    per step), best of REPEATS: the ceiling every simulated-seconds figure sits under."""
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene=SCENE, body=body, physical=physical).open()
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        return _best_step_s(rt.backend.client, steps)
    finally:
        rt.close()


def motors_off_step_s(n: int, physical: int, steps: int = 100) -> float:
    """What the kinematic pedestrians were not made of, measured: n puppets on the sidewalk, all of them pybullet
    multibodies, those past ``physical`` with their motors off (force 0) and their joints set back to where they
    were after each step (else their free joints fall onto their limits). Wall time of one step and those resets,
    best of REPEATS."""
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene=SCENE).open()
    backend = rt.backend
    try:
        for _ in range(WARMUP_TICKS):
            rt.tick()
        c = backend.client
        index = list(range(pb.getNumJoints(backend.bodies[0], physicsClientId=c)))  # a revolute joint per DOF
        held = []
        for body in backend.bodies[physical:]:
            pb.setJointMotorControlArray(body, index, pb.VELOCITY_CONTROL, targetVelocities=[0.0] * len(index),
                                         forces=[0.0] * len(index), physicsClientId=c)
            held.append((body, [[s[0]] for s in pb.getJointStates(body, index, physicsClientId=c)]))
        best = float("inf")
        for _ in range(REPEATS):
            start = time.perf_counter()
            for _ in range(steps):
                pb.stepSimulation(physicsClientId=c)
                for body, q in held:
                    pb.resetJointStatesMultiDof(body, index, targetValues=q, physicsClientId=c)
            best = min(best, (time.perf_counter() - start) / steps)
        return best
    finally:
        rt.close()


def scenery_step_s(steps: int = 200) -> float:
    """Wall time of one pybullet step of the scene's scenery alone (no puppet), best of REPEATS."""
    client = pb.connect(pb.DIRECT)
    try:
        with _quiet():
            pb.setPhysicsEngineParameter(constraintSolverType=pb.CONSTRAINT_SOLVER_LCP_DANTZIG,
                                         physicsClientId=client)
        build_scenery(client, load_scene(SCENE))
        return _best_step_s(client, steps)
    finally:
        pb.disconnect(client)


def _best_step_s(client: int, steps: int) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=client)
        best = min(best, (time.perf_counter() - start) / steps)
    return best


def chain_step_s(n_dofs: int, steps: int = 200) -> float:
    """Wall time of one pybullet step of a plain chain of n_dofs revolute joints (axes x, y, z in turn, 5 cm
    links of 0.3 kg, fixed base, no collisions), each held by a POSITION_CONTROL motor, under gravity, with
    the Dantzig solver the puppet uses (sim/backend.py), best of REPEATS."""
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
        return _best_step_s(client, steps)
    finally:
        pb.disconnect(client)


def frames_per_second(n: int, size_px: tuple[int, int]) -> float:
    rt = build("neutral", n, seed=1, rate_hz=30.0, backend="sim", scene=SCENE).open()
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


def _row(body: str, n: int, hz: float, speed: float, slip: Slip, aim: str = "") -> str:
    return (f"{body:>15}{n:>8}{hz:>12g}{speed:>16.2f}{1000 * slip.mean_m_s:>13.1f} mm/s{1000 * slip.p95_m_s:>11.1f}"
            f" mm/s  {aim}")


def _aim(ok: bool, text: str) -> str:
    return f"{'meets' if ok else 'MISSES'} the aim {text}"


def main() -> None:
    scene_hz = load_scene(SCENE).physics_hz or 240.0
    print(f"simulation: runtime + animation + physics, 30 Hz control, no rendering, the {SCENE} scene")
    print(f"{'body':>15}{'puppets':>8}{'physics Hz':>12}{'sim s / wall s':>16}{'slip mean':>18}{'slip p95':>16}")
    speed, slip = simulated_per_wall(1, 240, SIM_SECONDS[1])
    print(_row(REDUCED, 1, 240, speed, slip, _aim(speed >= AIM_ONE, f">= {AIM_ONE:g}x")), flush=True)
    speed, slip = simulated_per_wall(10, scene_hz, SIM_SECONDS[10])
    ok = speed >= AIM_TEN and slip.mean_m_s <= AIM_SLIP_M_S
    print(_row(REDUCED, 10, scene_hz, speed, slip, _aim(ok, f">= {AIM_TEN:g}x, slip <= {1000 * AIM_SLIP_M_S:g} mm/s "
                                                          f"({SCENE}'s physics_hz)")), flush=True)
    for n in (1, 10):
        speed, slip = simulated_per_wall(n, 240 if n == 1 else scene_hz, SIM_SECONDS[n], FULL)
        print(_row(FULL, n, 240 if n == 1 else scene_hz, speed, slip, "the full skeleton, for comparison"), flush=True)
    print(f"the curve, at the {SCENE}'s physics rate")
    for n, seconds in SIM_SECONDS.items():
        speed, slip = simulated_per_wall(n, scene_hz, seconds)
        print(_row(REDUCED, n, scene_hz, speed, slip), flush=True)
    print(f"ten puppets at other physics rates (the {SCENE}'s was chosen from these; the arms' lag: 99th percentile "
          "of how far they trail their targets)")
    for hz in OTHER_RATES_HZ:
        speed, slip = simulated_per_wall(10, hz, SIM_SECONDS[10])
        print(_row(REDUCED, 10, hz, speed, slip, f"arms' lag {arm_lag_rad(hz):.3f} rad"), flush=True)

    print("physics alone: one bare pybullet step, best of five runs")
    dofs = {body: len(SimBackend(body=body).joints) for body in (REDUCED, FULL)}  # no simulator yet
    for n in (1, 10):
        reduced, full = physics_step_s(n, REDUCED), physics_step_s(n, FULL)
        print(f"{n:>8} puppet(s): {REDUCED} ({dofs[REDUCED]} DOFs) {reduced * 1e6:7.0f} us, "
              f"{FULL} ({dofs[FULL]} DOFs) {full * 1e6:7.0f} us "
              f"({full / reduced:.1f}x); before any runtime work, at most {1 / (240 * reduced):.2f} simulated s "
              f"per wall s at 240 Hz, {1 / (scene_hz * reduced):.2f} at {scene_hz:g} Hz", flush=True)
    print(f"   the {SCENE}'s scenery alone: {scenery_step_s() * 1e6:7.0f} us per step", flush=True)
    print("plain chains: one pybullet step, every revolute joint with a POSITION_CONTROL motor")
    first = None
    for n in CHAIN_DOFS:
        step = chain_step_s(n)
        first = first or (n, step)
        print(f"{n:>8} DOFs: {step * 1e6:8.0f} us per step  ({step / first[1]:5.1f}x the {first[0]}-DOF chain; "
              f"DOFs squared: {(n / first[0]) ** 2:4.0f}x)", flush=True)

    print(f"forty pedestrians, physical and kinematic ({SCENE}, {scene_hz:g} Hz physics; a kinematic one is posed "
          "at its targets with no physics)")
    print(f"{'physical':>12}{'step':>10}{'sim s / wall s':>16}{'with a 640x480 video':>22}{'slip mean':>12}")
    for physical in (40, 6, 0):
        step = physics_step_s(40, physical=physical)
        speed, slip = simulated_per_wall(40, scene_hz, SIM_SECONDS[40], physical=physical)
        video, _ = simulated_per_wall(40, scene_hz, SIM_SECONDS[40], physical=physical, video_px=(640, 480))
        print(f"{physical:>12}{step * 1e6:>8.0f}us{speed:>16.2f}{video:>22.2f}{1000 * slip.mean_m_s:>7.1f} mm/s",
              flush=True)
    print(f"   not chosen: 6 driven + 34 puppets with their motors off, joints reset each step: "
          f"{motors_off_step_s(40, 6) * 1e6:.0f} us per step", flush=True)

    print(f"rendering: ER_TINY_RENDERER, the {SCENE} scene")
    print(f"{'pedestrians':>12}{'size':>10}{'frames/s':>10}")
    for n in (6, 40):
        for size in ((320, 240), (640, 480)):
            print(f"{n:>12}{size[0]:>6}x{size[1]:<4}{frames_per_second(n, size):>9.1f}", flush=True)


if __name__ == "__main__":
    main()
