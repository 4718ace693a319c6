"""The walk holds for hours, steers and stops, measured from the output joints (paper §4.2.1-4.2.3).

Every figure is measured from forward kinematics of the joint targets and root motion a run
writes (``--joints``; runtime.output.gait), never from the walk's own foot bookkeeping.
Bounds: the pelvis's lowest height per 2 s stays within 2 cm of the first 2 s (the legs do not
fold); the lowest sole point stays within 1 cm of the floor (no foot sinks or floats); planted
feet slip less than 5 mm/s on average.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.behaviour.agent import COLUMN, PARAMETERS, STYLES
from runtime.body.skeleton import load_body
from runtime.body.style import load_styles
from runtime.body.walk import Walk
from runtime.output.gait import FeetTrack, track_feet
from runtime.output.samples import JointRecorder

ROOT = Path(__file__).resolve().parents[2]
SK = load_body()
STYLE_FILES = load_styles()
PRESETS = "neutral,happy,sad,angry,worried,tired"  # every shipped style, and tiredness
SLIP_M_S, FLOOR_M, SINK_M = 0.005, 0.01, 0.02


def track_of(samples: dict[str, np.ndarray]) -> FeetTrack:
    assert tuple(samples["joint_names"]) == SK.names
    return track_feet(SK, samples["targets_rad"], samples["root_m"], samples["heading_rad"], samples["times"])


def pelvis_lows(track: FeetTrack, window_s: float = 2.0) -> np.ndarray:
    """(windows, n) the pelvis's lowest height in each window."""
    z = track.pelvis_m[..., 2]
    w = int(round(window_s / np.diff(track.times_s).mean()))
    k = len(z) // w
    return z[: k * w].reshape(k, w, -1).min(axis=1)


def assert_walk_holds(track: FeetTrack, two_sided: bool = True) -> None:
    lows = pelvis_lows(track)
    drift = lows - lows[0]
    assert drift.min() > -SINK_M, f"the pelvis sank by {-drift.min():.3f} m"
    if two_sided:
        assert drift.max() < SINK_M, f"the pelvis rose by {drift.max():.3f} m"
    assert track.lowest_m.min() > -FLOOR_M, f"a foot went {-track.lowest_m.min():.3f} m below the floor"
    assert track.lowest_m.max() < FLOOR_M, f"both feet were off the floor by {track.lowest_m.max():.3f} m"
    slip = track.slip_m_s()
    assert np.all(slip < SLIP_M_S), f"planted feet slip {np.round(1000 * slip, 1)} mm/s"


@pytest.mark.parametrize("rate_hz", [30, 100])
def test_ten_minutes_of_walking_hold_in_every_style(rate_hz: int, tmp_path: Path) -> None:
    joints = tmp_path / "walk.npz"
    out = subprocess.run([sys.executable, "-m", "runtime.cli", "run", "--agent", PRESETS, "--agents", "6",
                          "--seconds", "600", "--rate", str(rate_hz), "--trace", tmp_path / "t.jsonl",
                          "--joints", joints], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    samples = dict(np.load(joints))
    track = track_of(samples)
    assert track.times_s[-1] == pytest.approx(600.0, abs=0.1)
    assert_walk_holds(track)
    walked_m = np.linalg.norm(samples["root_m"][-1, :, :2] - samples["root_m"][0, :, :2], axis=1)
    assert np.all(walked_m > 300.0)  # they walked all the while (sad is the slowest, about 0.7 m/s)


def recorded_run(rt: runtime.Runtime, seconds: float, steer=None) -> dict[str, np.ndarray]:
    """Tick ``rt`` for ``seconds``, calling ``steer(rt)`` before each tick; the joint samples it wrote."""
    rt.recorder = JointRecorder(None, rt.joint_names, ())
    for _ in range(int(round(seconds / rt.period_s))):
        if steer is not None:
            steer(rt)
        rt.tick()
    return rt.recorder.arrays()


def test_a_figure_eight_keeps_the_feet_planted() -> None:
    rt = runtime.build(PRESETS, seed=4, rate_hz=30.0, backend=None)
    turn_rad_s, loop_s = 0.6, 2 * np.pi / 0.6

    def figure_eight(r: runtime.Runtime) -> None:
        r.steer(turn_rad_s=turn_rad_s if (r.t_s // loop_s) % 2 == 0 else -turn_rad_s)

    samples = recorded_run(rt, 2 * loop_s, figure_eight)
    assert_walk_holds(track_of(samples))
    heading = samples["heading_rad"]
    assert np.all(np.ptp(np.unwrap(heading, axis=0), axis=0) > 2 * np.pi - 0.3)  # each loop turned once round
    back = np.linalg.norm(samples["root_m"][-1, :, :2] - samples["root_m"][0, :, :2], axis=1)
    assert np.all(back < 1.5), back  # two opposite circles bring a walker back near its start


def test_stop_and_go_stands_with_both_feet_down_and_keeps_living() -> None:
    rt = runtime.build(PRESETS, seed=2, rate_hz=30.0, backend=None)
    plan = [(0.0, np.nan), (6.0, 0.0), (30.0, 1.0), (36.0, 0.0), (42.0, np.nan)]  # (from s, speed m/s)

    def stop_and_go(r: runtime.Runtime) -> None:
        r.steer(speed_m_s=next(v for t, v in reversed(plan) if r.t_s >= t - 1e-9))

    started = []
    rt.recorder = JointRecorder(None, rt.joint_names, ())
    for _ in range(int(50 / rt.period_s)):
        stop_and_go(rt)
        started += [e.t_s for e in rt.tick() if e.kind.value == "started"]
    samples = rt.recorder.arrays()
    track = track_of(samples)
    assert_walk_holds(track, two_sided=False)  # standing, the pelvis rises to its straight-leg height
    t = track.times_s
    still = (t > 14.0) & (t < 30.0)  # standing (stopping takes a few steps)
    soles = track.soles_m[still]
    assert np.abs(soles[..., 2]).max() < 0.002  # both feet down
    assert np.ptp(track.pelvis_m[still, :, :2], axis=0).max() < 1e-6  # not moving
    spine = samples["targets_rad"][still][:, :, SK.dof_indices(SK.upper_spine, "pitch")].sum(axis=2)
    assert np.all(np.ptp(spine, axis=0) > 0.01)  # the upper body breathes
    assert sum(14.0 < s < 30.0 for s in started) > 0  # subconscious actions go on while standing
    moving = (t > 32.0) & (t < 36.0)
    speed = np.linalg.norm(np.diff(track.pelvis_m[moving, :, :2], axis=0), axis=2).sum(axis=0) / 4.0
    np.testing.assert_allclose(speed, 1.0, atol=0.08)  # and walks on at the speed asked


def walk_alone(style: str, rate_hz: float, seconds: float, speed_m_s: float | None = None,
               params: np.ndarray | None = None) -> tuple[Walk, np.ndarray]:
    """The walk of one agent in one pure style: its joint targets (T, n_dofs) and the walk."""
    w = Walk(SK, 1)
    s = STYLE_FILES.blend(np.eye(len(STYLES))[[STYLES.index(style)]])
    params = np.zeros((1, len(PARAMETERS))) if params is None else params
    if speed_m_s is not None:
        w.steer(slice(None), speed_m_s)
    q = []
    for _ in range(int(round(seconds * rate_hz))):
        w.advance(1.0 / rate_hz, s, params)
        q.append(w.pose(s)[0])
    return w, np.array(q)


@pytest.mark.parametrize("rate_hz", [20, 30, 60, 100, 240])
def test_no_walk_target_asks_more_than_the_velocity_limit(rate_hz: int) -> None:
    for style in STYLES:
        for speed in (None, 2.0):  # the style's pace, and the fastest a user may ask (the gait adapts)
            _, q = walk_alone(style, rate_hz, 8.0, speed)
            use = np.abs(np.diff(q, axis=0)) * rate_hz / SK.max_velocity_rad_s
            worst = np.unravel_index(use.argmax(), use.shape)
            assert use.max() <= 1.0, (style, speed, SK.names[worst[1]], use.max())


def test_tiredness_slows_the_walk_lowers_the_arm_swing_and_bends_the_posture() -> None:
    rested, tired = np.zeros((1, len(PARAMETERS))), np.zeros((1, len(PARAMETERS)))
    tired[0, COLUMN["tiredness"]] = 1.0
    walks = {name: walk_alone("neutral", 60, 10.0, params=p) for name, p in (("rested", rested), ("tired", tired))}
    shoulder, neck = SK.dof("l_shoulder_pitch"), SK.dof("neck_pitch")
    late = slice(300, None)  # after the style has reached the gait
    speed = {k: w.root_m[0, 0] / 10.0 for k, (w, _) in walks.items()}
    swing = {k: np.ptp(q[late, shoulder]) for k, (_, q) in walks.items()}
    posture = {k: q[late, neck].mean() for k, (_, q) in walks.items()}
    assert speed["tired"] < 0.8 * speed["rested"]
    assert swing["tired"] < 0.6 * swing["rested"]
    assert posture["tired"] > posture["rested"] + 0.05


def test_a_lowered_speed_cap_is_lifted_once_clear_and_never_overflows() -> None:
    w = Walk(SK, 1)
    s = STYLE_FILES.blend(np.eye(len(STYLES))[[STYLES.index("neutral")]])
    params = np.zeros((1, len(PARAMETERS)))
    w.steer(slice(None), 2.0)  # the fastest a user may ask: the leg-speed guard caps it
    for _ in range(240):
        w.advance(1 / 60, s, params)
        w.pose(s)
    assert np.isfinite(w.speed_cap_m_s).all() and w.speed_cap_m_s[0] < 2.0
    w.steer(slice(None), 1.0)
    with np.errstate(over="raise"):  # the cap used to grow by 5 %/s for ever: inf (an overflow) after ~4 h
        for _ in range(60 * 60):
            w.advance(1 / 60, s, params)
            w.pose(s)
    assert np.isinf(w.speed_cap_m_s).all()  # clear of the limits: no cap at all


@pytest.mark.parametrize(("preset", "speed_m_s", "turn_rad_s"),
                         [("neutral", None, 1.2), ("sad", 0.3, -1.2), ("neutral", 0.0, 0.8), ("tired", 0.5, 1.2)])
def test_turning_as_fast_as_a_user_may_ask_keeps_the_feet_planted(preset: str, speed_m_s: float | None,
                                                                   turn_rad_s: float) -> None:
    """The hips' yaw range bounds how fast a walker can turn at its cadence; turning on the spot lifts the feet."""
    rt = runtime.build(preset, seed=0, rate_hz=30.0, backend=None)
    rt.steer(speed_m_s=np.nan if speed_m_s is None else speed_m_s, turn_rad_s=turn_rad_s)
    samples = recorded_run(rt, 15.0)
    track = track_of(samples)
    slip = track.slip_m_s()
    assert np.all(slip < SLIP_M_S), f"planted feet slip {np.round(1000 * slip, 1)} mm/s"
    assert track.lowest_m.min() > -FLOOR_M and track.lowest_m.max() < FLOOR_M
    turned = np.unwrap(samples["heading_rad"][:, 0])
    assert abs(turned[-1] - turned[0]) / 15.0 > 0.5  # it did turn, about half a turn every 6 s or faster


def test_an_emotion_set_mid_stride_reshapes_the_walk_without_a_jump() -> None:
    """The pelvis (which a simulated body's base follows) moves no more in one tick after happy turns sad than
    it does in a steady stride; before, the style jumped and the pelvis dropped 7 cm in one tick."""
    rt = runtime.build("happy", seed=0, rate_hz=30.0, backend=None)
    samples = recorded_run(rt, 5.0)
    steady = np.abs(np.diff(samples["root_m"][:, 0, 2])).max()
    rt.agents.set(0, "happy", 0.0)
    rt.agents.set(0, "sad", 1.0)
    after = recorded_run(rt, 5.0)
    assert np.abs(np.diff(after["root_m"][:, 0, 2])).max() <= 1.05 * steady
    # The sad posture (neck bowed) arrives well within the neck's velocity limit, not clamped to it.
    neck = SK.dof("neck_pitch")
    q = np.concatenate([samples["targets_rad"][-1:, 0, neck], after["targets_rad"][:30, 0, neck]])
    assert np.abs(np.diff(q)).max() * 30.0 < 0.5 * SK.max_velocity_rad_s[neck]
    assert after["root_m"][-1, 0, 2] != pytest.approx(samples["root_m"][-1, 0, 2], abs=1e-3)  # it did restyle
