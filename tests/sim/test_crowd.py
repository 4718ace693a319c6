"""The sidewalk's crowd: JuPedSim navigates, the walks follow, people come and go (issue 13).

Measured from what a run writes (the joints file's root motion and joint targets, the
trace's entered/left lines), never from the navigation's own state.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from runtime import build
from runtime.body.skeleton import load_body
from runtime.output.gait import track_feet
from sim.scene import load_scene

SIDEWALK = load_scene("sidewalk")
WALKABLE = Polygon(SIDEWALK.crowd.walkable_m)
TELEPORT_M = 0.5  # a root moving this far in one tick is a newcomer put at an entrance, not a step


@pytest.fixture(scope="module")
def crowd_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, list[dict]]:
    """60 s of 20 pedestrians on the sidewalk through the CLI (record backend: the walk's own joints)."""
    out = tmp_path_factory.mktemp("crowd")
    proc = subprocess.run([sys.executable, "-m", "runtime.cli", "run", "--scene", "sidewalk", "--backend", "record",
                           "--agents", "20", "--seconds", "60", "--seed", "3", "--trace", str(out / "t.jsonl"),
                           "--joints", str(out / "j.npz")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(line) for line in (out / "t.jsonl").read_text().splitlines()]
    samples = dict(np.load(out / "j.npz"))
    return samples, lines


def _empty(samples: dict, lines: list[dict]) -> np.ndarray:
    """(T, n) slots holding no one: from a ``left`` line to the slot's next ``entered`` (who left walks on, off
    the end of the walkway, while no entrance has room for a newcomer)."""
    times, empty = samples["times"], np.zeros(samples["root_m"].shape[:2], dtype=bool)
    gone: dict[int, float] = {}
    for e in lines:
        if e.get("event") == "left":
            gone[e["agent"]] = e["t"]
        elif e.get("event") == "entered" and e["agent"] in gone:
            empty[(times >= gone.pop(e["agent"])) & (times < e["t"]), e["agent"]] = True
    for agent, t in gone.items():
        empty[times >= t, agent] = True
    return empty


def test_no_two_pedestrians_come_closer_than_0_3_m(crowd_run: tuple[dict, list[dict]]) -> None:
    samples, lines = crowd_run
    xy = samples["root_m"][..., :2]  # (T, n, 2) pelvis centres
    apart = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1) + np.eye(xy.shape[1]) * 1e9
    empty = _empty(samples, lines)  # nobody there
    apart[empty] = np.inf
    apart.transpose(0, 2, 1)[empty] = np.inf
    t, a, b = np.unravel_index(np.argmin(apart), apart.shape)
    assert apart.min() >= 0.3, f"agents {a} and {b} {apart.min():.3f} m apart at {samples['times'][t]:.2f} s"


def test_nobody_leaves_the_walkable_area(crowd_run: tuple[dict, list[dict]]) -> None:
    samples, lines = crowd_run
    xy = samples["root_m"][..., :2][~_empty(samples, lines)]
    outside = [p for p in xy[::7] if not WALKABLE.contains(Point(p))]
    assert not outside, f"{len(outside)} pelvis positions outside the walkway, e.g. {outside[0]}"


def test_everyone_who_enters_leaves_at_an_exit_or_is_still_walking(crowd_run: tuple[dict, list[dict]]) -> None:
    samples, lines = crowd_run
    entered = [e for e in lines if e.get("event") == "entered"]
    left = {e["person"]: e for e in lines if e.get("event") == "left"}
    assert len(entered) > 20 and len(left) >= len(entered) - 20  # people came and went
    current = {}
    for e in entered:
        current[e["agent"]] = e["person"]
        assert set(e["params"]) >= {"happy", "sad", "tiredness"} and e["preset"]
    still = set(current.values())
    for e in entered:
        assert (e["person"] in left) != (e["person"] in still), e  # left, or walking at the end: not both
    exits = [Polygon(end.exit_m).buffer(TELEPORT_M * 2) for end in SIDEWALK.crowd.ends]  # the body lags a little
    for person, e in left.items():
        assert any(x.contains(Point(e["at_m"])) for x in exits), f"person {person} left at {e['at_m']}: no exit there"
    end = samples["root_m"][-1, :, :2][~_empty(samples, lines)[-1]]
    assert all(WALKABLE.contains(Point(p)) for p in end)


def test_feet_stay_planted_while_the_crowd_steers(crowd_run: tuple[dict, list[dict]]) -> None:
    """Planted-foot slip from FK of the output joints, over every tick but a newcomer's arrival."""
    samples, _ = crowd_run
    track = track_feet(load_body(), samples["targets_rad"], samples["root_m"], samples["heading_rad"],
                       samples["times"])
    jump = np.linalg.norm(np.diff(samples["root_m"][..., :2], axis=0), axis=-1) > TELEPORT_M  # (T-1, n)
    dt = np.diff(track.times_s)[:, None, None]
    speed = np.linalg.norm(np.diff(track.soles_m[..., :2], axis=0), axis=-1).mean(axis=-1) / dt  # (T-1, n, 2)
    held = track.planted()
    held = held[1:] & held[:-1] & ~jump[..., None]
    heading_change = np.abs(np.diff(np.unwrap(samples["heading_rad"], axis=0), axis=0))[~jump]
    assert heading_change.max() > 0.01, "nobody turned: the navigation steered nothing"
    assert speed[held].mean() < 0.005, f"planted feet slide {1000 * speed[held].mean():.1f} mm/s"


def test_slots_are_reused_over_ten_minutes(tmp_path: Path) -> None:
    """More people pass than there are slots, each drawn afresh: its own preset and parameters in the
    trace, its own base rates in the behaviour."""
    rt = build("neutral", 8, seed=5, rate_hz=20.0, backend=None, scene="sidewalk")
    from runtime.output.trace import TraceWriter

    rt.trace = TraceWriter(tmp_path / "t.jsonl", rt.header(5, "none"), rt.behaviour.catalog.names)
    rates_before = rt.behaviour.base_rates_hz.copy()
    with rt:
        rt.run(600.0)
    lines = [json.loads(line) for line in (tmp_path / "t.jsonl").read_text().splitlines()[1:]]
    entered = [e for e in lines if e["event"] == "entered"]
    assert len(entered) > 4 * 8, len(entered)
    assert [e["person"] for e in entered] == list(range(len(entered)))  # numbered as they come
    assert len({e["preset"] for e in entered}) >= 5  # the scene's preset mix
    drawn = [json.dumps(e["params"], sort_keys=True) for e in entered if e["preset"] == "random"]
    assert len(drawn) >= 3 and len(set(drawn)) == len(drawn)  # each member of the public drawn afresh
    assert (rt.behaviour.base_rates_hz != rates_before).any(axis=1).all()  # every slot has had newcomers
    # A newcomer's queued and running actions are the old person's no more: all cancelled at the change.
    changes = {(e["t"], e["agent"]) for e in entered if e["t"] > 0}
    cancelled = {(e["t"], e["agent"]) for e in lines if e["event"] == "cancelled"}
    assert cancelled and cancelled <= changes
    at = {(e["t"], e["agent"]): i for i, e in enumerate(lines) if e["event"] == "entered"}
    assert all(i < at[e["t"], e["agent"]] for i, e in enumerate(lines) if e["event"] == "cancelled")  # the old one's


def test_puppets_follow_the_crowd_with_planted_feet_and_newcomers_are_put_not_dragged() -> None:
    """The sim backend under the crowd: people leave and come (their puppets put at the entrance at once, not
    swept there), and the stance feet, measured in pybullet, slide under 10 mm/s."""
    rt = build("neutral", 8, seed=3, rate_hz=30.0, backend="sim", scene="sidewalk")
    with rt:
        for _ in range(40 * 30):
            rt.tick()
        slip = rt.backend.slip()
        newcomers = int(rt.person.max()) + 1 - 8
    assert newcomers >= 2
    assert slip.stance_s > 100 and slip.mean_m_s < 0.010, slip
