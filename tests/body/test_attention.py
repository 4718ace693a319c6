"""What draws a look (issue 13): look-around glances go to what is near the walker as the look starts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import stats

from runtime.behaviour.agent import AgentModel, load_physiology, load_preset
from runtime.behaviour.catalog import load_catalog
from runtime.behaviour.par import PAR, QueueName
from runtime.body import attention
from runtime.body.animation import BodyAnimation
from runtime.body.motion import load_motions
from runtime.body.skeleton import load_body, wrap_angle
from runtime.body.style import load_styles
from sim.scene import load_scene

SK = load_body()
CATALOG = load_catalog()
MOTIONS = load_motions(CATALOG, SK)
LOOK = CATALOG["look_around"].index
NEAR = MOTIONS.by_action[LOOK].look.near
SIDEWALK = load_scene("sidewalk").objects_m
ALPHA = 0.01  # significance of each statistical test here


def _look_par(pid: int, agent: int) -> PAR:
    spec = CATALOG.actions[LOOK]
    return PAR(id=pid, agent=agent, action=LOOK, queue=QueueName.SUBCONSCIOUS, duration_s=3.0, priority=1.0,
               patience_s=5.0, urgency_per_s=0.0, alternatives=spec.alternatives, preferred=spec.alternatives[0],
               queued_s=0.0, granted=spec.alternatives[0], started_s=0.0)


def _walkers(x_m: np.ndarray, seed: int) -> list[tuple[str, ...]]:
    """Walkers on the sidewalk's road side (y -1 m) at x_m, all heading +x (so none is oncoming to another),
    each starting one look_around in the sidewalk scene: what each looked at."""
    n = len(x_m)
    agents = AgentModel.from_presets([load_preset("neutral")] * n, np.random.default_rng(0), load_physiology())
    anim = BodyAnimation(SK, load_styles(), MOTIONS, CATALOG, agents, np.random.default_rng(seed),
                         objects=SIDEWALK, start_m=np.column_stack([x_m, np.full(n, -1.0), np.zeros(n)]),
                         heading_rad=np.zeros(n))
    pars = [_look_par(a, a) for a in range(n)]
    for par in pars:
        anim.start(par)
    return [par.looked_at for par in pars]


def test_a_walker_looks_at_the_kiosk_more_often_when_near_it() -> None:
    # Walkers strung along the sidewalk; the kiosk (look point at x 2.5, y 2.7) draws the glances of those
    # near it more often than those farther ahead, and never of those beyond range or past it. The old rule
    # (a target drawn uniformly among the scene's objects, wherever the walker is) fails every part.
    x_m = np.random.default_rng(11).uniform(-25.0, 25.0, 3000)
    looked = np.array(["kiosk" in names for names in _walkers(x_m, seed=5)])
    kiosk = SIDEWALK["kiosk"]
    distance = np.hypot(kiosk[0] - x_m, kiosk[1] + 1.0)
    near, farther = distance < 5.0, (distance > 7.0) & (distance < NEAR.range_m) & (x_m < kiosk[0])
    out_of_range, past = distance > NEAR.range_m, x_m > kiosk[0] + 2.0
    table = [[looked[near].sum(), (~looked[near]).sum()], [looked[farther].sum(), (~looked[farther]).sum()]]
    assert stats.fisher_exact(table, alternative="greater")[1] < ALPHA, table
    assert looked[near].mean() > 0.2, looked[near].mean()  # and it is looked at often when near
    assert not looked[out_of_range].any() and not looked[past].any()


def _distance_and_bearing(points_m: np.ndarray, at_m: np.ndarray, heading_rad: float) -> tuple[np.ndarray, ...]:
    gap = points_m[:, :2] - at_m[:2]
    return np.hypot(gap[:, 0], gap[:, 1]), np.abs(wrap_angle(np.arctan2(gap[:, 1], gap[:, 0]) - heading_rad))


def test_only_what_is_near_and_ahead_or_beside_is_chosen() -> None:
    # Property over random walkers, objects and pedestrians: an object weighs exactly when it is within range
    # and within the field, a pedestrian only then and only while oncoming, and weights fall with distance.
    rng = np.random.default_rng(3)
    for _ in range(200):
        n, k = 6, 4
        root = np.column_stack([rng.uniform(-12, 12, (n, 2)), np.full(n, 0.9)])
        heading, speed = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, 1.6, n)
        objects = np.column_stack([rng.uniform(-12, 12, (k, 2)), rng.uniform(0, 2, k)])
        on_objects, on_agents = attention.weights(NEAR, 0, root, heading, speed, objects)
        for points, w, kind in ((objects, on_objects, NEAR.object_weight), (root, on_agents, NEAR.pedestrian_weight)):
            d, bearing = _distance_and_bearing(points, root[0], heading[0])
            inside = (d < NEAR.range_m) & (bearing <= NEAR.field_rad)
            assert np.all(w[~inside] == 0.0)
            assert np.all(w <= kind * np.maximum(1 - d / NEAR.range_m, 0.0) + 1e-12)  # the nearer, the heavier
            if w is on_objects:
                assert np.all((w > 0) == inside)
        opposite = np.abs(wrap_angle(heading - heading[0] - np.pi)) <= NEAR.oncoming_rad
        assert on_agents[0] == 0.0 and np.all(on_agents[~opposite] == 0.0)


def test_an_oncoming_pedestrian_is_a_candidate_and_one_walking_alongside_or_past_is_not() -> None:
    # Agent 0 walks +x at 1.3 m/s from the origin. 1: oncoming, 6 m ahead and 1 m aside. 2: walking the same
    # way ahead, slower (the gap closing, but not oncoming). 3: opposite heading but already past (beside, the gap opening). 4: facing it but both
    # standing (nothing closing). 5: oncoming but 14 m away (out of range).
    root = np.array([[0.0, 0.0, 0.9], [6.0, 1.0, 0.9], [2.0, -1.0, 0.9], [-0.3, 2.0, 0.9], [5.0, -1.5, 0.9],
                     [14.0, 0.5, 0.9]])
    heading = np.array([0.0, np.pi, 0.0, np.pi, np.pi, np.pi])
    speed = np.array([1.3, 1.3, 0.9, 1.3, 0.0, 1.3])
    _, on_agents = attention.weights(NEAR, 0, root, heading, speed, np.zeros((0, 3)))
    assert on_agents[1] > 0.0
    assert np.all(on_agents[[0, 2, 3, 5]] == 0.0)
    speed[0] = 0.0  # agent 0 standing too: 4 is no nearer for it
    _, on_agents = attention.weights(NEAR, 0, root, heading, speed, np.zeros((0, 3)))
    assert on_agents[4] == 0.0 and on_agents[1] > 0.0  # 1 still approaches


def test_nothing_near_leaves_every_glance_to_a_drawn_point() -> None:
    picks = attention.choose(NEAR, 5, np.zeros(7), np.random.default_rng(0))
    assert np.all(picks == attention.NOTHING)
    assert all(names == () for names in _walkers(np.array([-60.0, 60.0]), seed=1))


def test_glance_targets_follow_their_weights() -> None:
    # Chi-square of many draws against the configured weights: the glance weight against two candidates.
    near = replace(NEAR, glance_weight=1.0)
    candidates = np.array([0.5, 1.5])
    picks = attention.choose(near, 30000, candidates, np.random.default_rng(2))
    counts = np.bincount(picks + 1, minlength=3)
    expected = np.array([1.0, 0.5, 1.5]) / 3.0 * len(picks)
    assert stats.chisquare(counts, expected).pvalue > ALPHA, counts
