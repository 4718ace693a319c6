"""The agent model (§3.3): presets, evolving physiology, resets, the API, style weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime import build
from runtime.behaviour.agent import COLUMN, EMOTIONS, STYLES, AgentModel, load_physiology, load_preset
from runtime.base.errors import AmbleError
from runtime.behaviour.par import EventKind
from runtime.behaviour.resources import Resource

PHYSIOLOGY = load_physiology()


def agents(preset: str, n: int = 1, seed: int = 0) -> AgentModel:
    return AgentModel.from_presets([load_preset(preset)] * n, np.random.default_rng(seed), PHYSIOLOGY)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.001, 0.5), st.integers(1, 50))
def test_growth_does_not_depend_on_tick_length(dt_s: float, steps: int) -> None:
    many, one = agents("neutral"), agents("neutral")
    for _ in range(steps):
        many.update(dt_s)
    one.update(dt_s * steps)
    np.testing.assert_allclose(many.params, one.params, rtol=1e-9, atol=1e-12)
    assert np.all((0 <= many.params) & (many.params <= 1))


def test_tiredness_boredom_itch_grow_while_awake() -> None:
    a = agents("neutral")
    before = a.params.copy()
    a.update(60.0)
    for name in ("tiredness", "boredom", "itch_head", "itch_body"):
        assert a.params[0, COLUMN[name]] > before[0, COLUMN[name]]
    for name in EMOTIONS:
        assert a.params[0, COLUMN[name]] == before[0, COLUMN[name]]


def test_scratching_the_head_resets_head_itch_in_a_run() -> None:
    rt = build("bored", 20, seed=2, animate=False, backend=None)
    rt.agents.params[:, COLUMN["itch_head"]] = 0.9
    seen = 0
    for _ in range(30 * 120):
        for e in rt.tick():
            if e.kind is EventKind.FINISHED and rt.behaviour.catalog.names[e.par.action] == "scratch_head":
                assert rt.agents.params[e.par.agent, COLUMN["itch_head"]] == 0.0
                seen += 1
    assert seen > 0


def test_set_changes_state_and_rejects_bad_values() -> None:
    a = agents("neutral", 2)
    a.set(1, "sad", 0.7)
    a.set(1, "role", "speaking")
    a.set(0, "handedness", 0.2)
    assert a.params[1, COLUMN["sad"]] == 0.7 and a.params[1, COLUMN["speaking"]] == 1.0
    assert a.handedness[0] == 0.2
    for agent, name, value in [(0, "sad", 1.5), (0, "glee", 0.5), (0, "role", "dancing"), (5, "sad", 0.1)]:
        with pytest.raises(AmbleError):
            a.set(agent, name, value)


def test_random_preset_draws_from_its_distributions() -> None:
    a = agents("random", 20000, seed=3)
    left = 1 - a.dominant_right.mean()
    assert abs(left - 0.1) < 4 * np.sqrt(0.1 * 0.9 / 20000)
    happy = a.params[:, COLUMN["happy"]]
    assert abs(happy.mean() - 1.5 / 5.5) < 0.01  # beta(1.5, 4) mean
    speaking = a.params[:, COLUMN["speaking"]].mean()
    assert abs(speaking - 0.15) < 0.01
    assert np.all((0 <= a.params) & (a.params <= 1))
    assert len(np.unique(happy)) > 19000  # individuals, not clones


def test_presets_that_share_a_name_keep_their_own_values(tmp_path: Path) -> None:
    own = tmp_path / "sad.yaml"
    own.write_text(Path(load_preset("sad").values["happy"].file).read_text().replace("happy: 0.0", "happy: 1.0"))
    a = AgentModel.from_presets([load_preset("sad"), load_preset(own)], np.random.default_rng(0), PHYSIOLOGY)
    assert a.params[:, COLUMN["happy"]].tolist() == [0.0, 1.0]


def test_style_weights_are_a_barycenter() -> None:
    a = agents("neutral", 3)
    np.testing.assert_allclose(a.style_weights()[0], [1, 0, 0, 0, 0])  # neutral preset: pure neutral style
    a.set(1, "sad", 1.0)
    np.testing.assert_allclose(a.style_weights()[1], np.eye(len(STYLES))[STYLES.index("sad")])
    for e in EMOTIONS:
        a.set(2, e, 0.9)
    w = a.style_weights()
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert np.all(w >= 0) and w[2, 0] == 0


def test_planned_api_outranks_subconscious() -> None:
    rt = build("neutral", 1, seed=0, animate=False, backend=None)
    rt.tick()
    e = rt.plan(0, "gesture_point", duration_s=2.0, hand=Resource.LEFT_ARM)
    assert e.par.alternatives[0] & Resource.LEFT_ARM
    events = rt.tick()
    started = [x for x in events if x.kind is EventKind.STARTED and x.par is e.par]
    assert started and e.par.granted & Resource.LEFT_ARM
    with pytest.raises(AmbleError, match="unknown action"):
        rt.plan(0, "moonwalk")
