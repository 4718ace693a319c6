"""Rig configs (drivers/dynamixel/rig.py): validation with one clear message, canonical -> rig mapping, ticks <-> rad."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from drivers.dynamixel.backend import latency_timer_warning
from drivers.dynamixel.rig import Rig, RigMap, load_rig, rad_to_ticks, ticks_to_rad
from runtime.base.errors import ConfigError
from runtime.behaviour.resources import Resource
from runtime.body.skeleton import load_body

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "configs" / "rigs" / "upper_body_xl430.yaml"
TICKS_PER_RAD = 4096 / (2 * math.pi)


def rig_variant(tmp_path: Path, edit: Callable[[dict[str, Any]], None], name: str = "variant") -> Path:
    """A copy of the shipped rig, changed by ``edit``, at tmp_path/rigs/<name>.yaml (so `amble check` knows it)."""
    data = yaml.safe_load(SHIPPED.read_text(encoding="utf-8"))
    edit(data)
    path = tmp_path / "rigs" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


BUSY_HOST_LATENCY_MS, BUSY_HOST_PATIENCE_S = 40, 3.0


def busy_host(data: dict[str, Any]) -> None:
    """A rig config edit for tests on the emulated bus: allow 40 ms of adapter latency per packet (shipped: 4),
    and at start-up 3 s of asking again (shipped: 1 s).

    The emulator is a thread of the test process; on a loaded machine its replies come tens of ms
    late, and it has been seen silent for a second or more, where a real adapter's silence would be
    a servo that went away. The packet timeout this gives (about 82 ms) stays under the 100 ms bus
    watchdog. What the shipped figures cost and allow is measured in bench/bench_bus.py.
    """
    data["bus"]["latency_ms"] = BUSY_HOST_LATENCY_MS
    data["faults"]["startup_patience_s"] = BUSY_HOST_PATIENCE_S


def on_a_busy_host(rig: Rig) -> Rig:
    """``rig`` with the allowances of ``busy_host``."""
    return dataclasses.replace(rig, bus=dataclasses.replace(rig.bus, latency_ms=float(BUSY_HOST_LATENCY_MS)),
                               faults=dataclasses.replace(rig.faults, startup_patience_s=BUSY_HOST_PATIENCE_S))


def test_shipped_rig_loads() -> None:
    rig = load_rig("upper_body_xl430")
    assert len(rig.joints) == 14
    assert len({j.servo_id for j in rig.joints}) == 14
    assert {j.model.name for j in rig.joints} == {"XL430-W250", "XM430-W350"}
    canonical = set(load_body(rig.body).names)
    for j in rig.joints:
        assert set(j.source) <= canonical
        assert j.min_rad <= j.rest_rad <= j.max_rad
        for angle in (j.min_rad, j.max_rad):
            assert 0 <= j.to_ticks(angle) <= 4095
    assert rig.bus.baud_bps == 1_000_000 and rig.bus.protocol == 2.0
    torso = next(j for j in rig.joints if j.name == "torso_yaw")
    assert torso.source == {f"spine{k}_yaw": 1.0 for k in range(17)}


def _set(path: str, value: object) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node[key]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value
    return edit


_DELETE = object()

BAD = {
    "duplicate id": (_set("joints.neck_tilt.id", 3), "joints.neck_tilt.id", "neck_pan has ID 3"),
    "limit outside the servo": (_set("joints.l_elbow.max_rad", 3.3), "joints.l_elbow.max_rad", "servo's range"),
    "no mapping": (_set("joints.neck_pan.from", _DELETE), "joints.neck_pan.from", "missing key"),
    "empty mapping": (_set("joints.neck_pan.from", {}), "joints.neck_pan.from", "mapping from canonical joints"),
    "unknown canonical joint": (_set("joints.neck_pan.from", {"nek_yaw": 1.0}), "joints.neck_pan.from.nek_yaw",
                                "did you mean: neck_yaw"),
    "unknown model": (_set("joints.l_elbow.model", "xl430_w999"), "joints.l_elbow.model", "xl430_w250"),
    "zero direction": (_set("joints.l_elbow.direction", 0), "joints.l_elbow.direction", "+1 or -1"),
    "rest outside limits": (_set("joints.l_elbow.rest_rad", -0.5), "joints.l_elbow.rest_rad", ">= 0"),
    "legs resource": (_set("joints.l_elbow.resource", "legs"), "joints.l_elbow.resource", "left_arm"),
    "odd return delay": (_set("bus.return_delay_us", 3), "bus.return_delay_us", "2 us steps"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_rig_is_one_clear_config_error(tmp_path: Path, case: str) -> None:
    edit, key, hint = BAD[case]
    path = rig_variant(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert info.value.file == str(path)
    assert info.value.key == key
    assert hint in str(info.value)


def test_limit_checked_through_zero_offset_and_direction(tmp_path: Path) -> None:
    """2.3 rad fits the servo at offset 0, but not once the offset eats the range (either direction)."""
    def edit(data: dict[str, Any]) -> None:
        data["joints"]["l_elbow"]["zero_offset_ticks"] = 1500   # 0 rad at 3548: 0.84 rad left to 4095
        data["joints"]["r_elbow"]["zero_offset_ticks"] = -1500  # direction -1: 0 rad at 548, 0.84 rad to 0
    path = rig_variant(tmp_path, edit)
    with pytest.raises(ConfigError, match="l_elbow.max_rad.*0.8391"):
        load_rig(path)
    path = rig_variant(tmp_path, lambda d: (edit(d), d["joints"]["l_elbow"].update(max_rad=0.8)))
    with pytest.raises(ConfigError, match="r_elbow.max_rad"):
        load_rig(path)
    load_rig(rig_variant(tmp_path, lambda d: (edit(d), d["joints"]["l_elbow"].update(max_rad=0.8),
                                              d["joints"]["r_elbow"].update(max_rad=0.8))))


def _amble(*args: object, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "runtime.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def test_check_and_run_exit_2_with_one_message(tmp_path: Path) -> None:
    path = rig_variant(tmp_path, _set("joints.neck_tilt.id", 3), "twice")
    for args in (("check", path), ("run", "--backend", "dynamixel", "--rig", path, "--port", "emulated",
                                   "--seconds", "1")):
        proc = _amble(*args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "joints.neck_tilt.id" in lines[0], proc.stderr
    proc = _amble("check", SHIPPED, cwd=tmp_path)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr


def test_rig_options_only_with_the_dynamixel_backend(tmp_path: Path) -> None:
    proc = _amble("run", "--rig", "upper_body_xl430", "--seconds", "1", cwd=tmp_path)
    assert proc.returncode == 2 and "--backend dynamixel" in proc.stderr


# -- the canonical -> rig mapping -----------------------------------------------------------

def test_torso_yaw_is_the_sum_of_the_spine_yaws() -> None:
    rig = load_rig("upper_body_xl430")
    names = load_body(rig.body).names
    mapping = RigMap(rig, names)
    rng = np.random.default_rng(3)
    canonical = rng.uniform(-0.05, 0.05, (1, len(names)))
    rig_rad = mapping(canonical)
    assert rig_rad.shape == (1, 14)
    yaw = [names.index(f"spine{k}_yaw") for k in range(17)]
    assert rig_rad[0, rig.names.index("torso_yaw")] == pytest.approx(canonical[0, yaw].sum())
    pan = rig_rad[0, rig.names.index("neck_pan")]
    assert pan == pytest.approx(canonical[0, names.index("neck_yaw")] + canonical[0, names.index("head_yaw")])
    assert mapping.missing == ()
    assert "pelvis_yaw" in mapping.unused and "l_knee_pitch" in mapping.unused


def test_undriven_canonical_joints_count_as_zero() -> None:
    rig = load_rig("upper_body_xl430")
    nothing = RigMap(rig, ())
    assert np.array_equal(nothing(np.zeros((1, 0))), np.array([[j.offset_rad for j in rig.joints]]))
    assert "not driven and count as 0 rad" in nothing.describe()
    some = RigMap(rig, ("neck_yaw", "l_elbow_pitch"))
    out = some(np.array([[0.3, 1.2]]))[0]
    assert out[rig.names.index("neck_pan")] == pytest.approx(0.3)  # head_yaw is missing: 0
    assert out[rig.names.index("l_elbow")] == pytest.approx(1.2)
    assert out[rig.names.index("r_elbow")] == 0.0
    assert "head_yaw" in some.missing


def test_resources_of_lost_joints() -> None:
    rig = load_rig("upper_body_xl430")
    assert rig.resources({"l_elbow"}) == Resource.LEFT_ARM
    assert rig.resources({"neck_pan", "torso_pitch"}) == Resource.HEAD | Resource.UPPER_TORSO
    assert rig.resources(set()) == Resource(0)


# -- ticks <-> radians -----------------------------------------------------------------------

@given(ticks=st.integers(0, 4095), offset=st.integers(-2048, 2047), direction=st.sampled_from([-1, 1]))
def test_ticks_to_rad_and_back_is_exact(ticks: int, offset: int, direction: int) -> None:
    zero = np.array([2048 + offset])
    d = np.array([direction])
    angle = ticks_to_rad(np.array([ticks]), zero, d, TICKS_PER_RAD)
    assert rad_to_ticks(angle, zero, d, TICKS_PER_RAD)[0] == ticks


@given(angle=st.floats(-3.0, 3.0), offset=st.integers(-200, 200), direction=st.sampled_from([-1, 1]))
def test_rad_to_ticks_and_back_within_half_a_tick(angle: float, offset: int, direction: int) -> None:
    zero = np.array([2048 + offset])
    d = np.array([direction])
    ticks = rad_to_ticks(np.array([angle]), zero, d, TICKS_PER_RAD)
    back = ticks_to_rad(ticks, zero, d, TICKS_PER_RAD)[0]
    assert abs(back - angle) <= 0.5 / TICKS_PER_RAD + 1e-12


def test_direction_and_zero_mean_what_the_rig_config_says() -> None:
    # +0.5 rad from a zero of 2148 ticks is 325.95 ticks along the horn's direction
    for direction, ticks in ((1, 2474), (-1, 1822)):
        assert rad_to_ticks(np.array([0.5]), np.array([2148]), np.array([direction]), TICKS_PER_RAD)[0] == ticks


def test_latency_timer_warning(tmp_path: Path) -> None:
    (tmp_path / "ttyUSB7").mkdir()
    timer = tmp_path / "ttyUSB7" / "latency_timer"
    timer.write_text("16\n")
    latency_ms, warning = latency_timer_warning("/dev/ttyUSB7", sysfs=tmp_path)
    if sys.platform.startswith("linux"):
        assert latency_ms == 16
        assert "echo 1" in warning and str(timer) in warning and "udev" in warning
    timer.write_text("1\n")
    assert latency_timer_warning("/dev/ttyUSB7", sysfs=tmp_path)[1] is None
    assert latency_timer_warning("/dev/pts/3", sysfs=tmp_path) == (None, None)
