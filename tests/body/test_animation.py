"""The animation system (§4.2): kinematics, walking, styles, action motions, blending, BVH."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from runtime import build
from hypothesis import given, settings
from hypothesis import strategies as st

from runtime.behaviour.agent import PARAMETERS, STYLES, AgentModel, load_physiology, load_preset
from runtime.body.animation import BodyAnimation
from runtime.behaviour.catalog import load_catalog
from runtime.body.ik import swivel_direction, two_bone
from runtime.body.motion import load_motions
from runtime.behaviour.par import PAR, QueueName
from runtime.behaviour.resources import Resource
from runtime.body.skeleton import joint_angles, load_body, local_rotation, wrap_angle
from runtime.body.style import GAIT, STYLE_DOFS, curve, load_styles
from runtime.body.walk import Walk

SK = load_body()
STYLE_FILES = load_styles()
CATALOG = load_catalog()
MOTIONS = load_motions(CATALOG, SK)
DT_S = 1 / 30
NEUTRAL_PARAMS = np.zeros((1, len(PARAMETERS)))  # every agent parameter at 0: the style alone


def pure(style: str, n: int = 1):
    return STYLE_FILES.blend(np.tile(np.eye(len(STYLES))[STYLES.index(style)], (n, 1)))


def walk_frames(style: str, seconds: float, dt_s: float = DT_S) -> tuple[Walk, list]:
    w, s = Walk(SK, 1), pure(style)
    frames = []
    for _ in range(int(seconds / dt_s)):
        w.advance(dt_s, s, NEUTRAL_PARAMS)
        q = w.pose(s)
        frames.append((w.phase[0], q, *SK.fk(q, w.root_m, w.heading_rad)))
    return w, frames


# -- kinematics ---------------------------------------------------------------------------

def test_fk_of_the_rest_pose_is_an_upright_adult() -> None:
    q = np.zeros((1, len(SK.dofs)))
    rot, pos = SK.fk(q, np.array([[0.0, 0.0, 0.93]]), np.zeros(1))
    assert len(SK.spine) == 17 and SK.special == 13 and len(SK.dofs) == 88
    assert SK.site("crown", rot, pos)[0, 2] == pytest.approx(SK.height_m, abs=0.02)
    assert SK.site("l_hand", rot, pos)[0, 1] > 0 > SK.site("r_hand", rot, pos)[0, 1]
    assert SK.site("nose", rot, pos)[0, 0] > 0  # faces +x


@pytest.mark.parametrize("shared", [False, True])
def test_fk_matches_a_joint_by_joint_product(shared: bool) -> None:
    # fk shares equal local rotations and sums a spine chain's positions at once; a plain loop over the
    # joints is the reference. shared: the spine groups (and the pelvis with them) carry equal angles.
    rng = np.random.default_rng(3)
    n = 4
    q = rng.uniform(SK.lower_rad, SK.upper_rad, (n, len(SK.dofs)))
    if shared:
        for group in ((0, *SK.lower_spine), SK.upper_spine):
            for j in group[1:]:
                q[:, list(SK.joints[j].dofs)] = q[:, list(SK.joints[group[0]].dofs)]
    root, yaw = rng.normal(size=(n, 3)), rng.uniform(-np.pi, np.pi, n)
    rot, pos = SK.fk(q, root, yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    heading = np.zeros((n, 3, 3))
    heading[:, 0, 0], heading[:, 0, 1], heading[:, 1, 0], heading[:, 1, 1], heading[:, 2, 2] = c, -s, s, c, 1.0
    want_rot, want_pos = {}, {}
    for j, joint in enumerate(SK.joints):
        if joint.parent < 0:
            want_rot[j], want_pos[j] = heading @ local_rotation(joint, q), root
        else:
            parent = want_rot[joint.parent]
            want_rot[j] = parent @ local_rotation(joint, q)
            want_pos[j] = want_pos[joint.parent] + parent @ joint.offset_m
        np.testing.assert_allclose(rot[:, j], want_rot[j], atol=1e-12)
        np.testing.assert_allclose(pos[:, j], want_pos[j], atol=1e-12)


def test_joint_angles_round_trip_every_joint() -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(SK.lower_rad, SK.upper_rad, (500, len(SK.dofs)))
    for joint in SK.joints:
        d = list(joint.dofs)
        angles = joint_angles(joint, local_rotation(joint, q), SK.lower_rad[d], SK.upper_rad[d])
        assert np.all((angles >= SK.lower_rad[d] - 1e-9) & (angles <= SK.upper_rad[d] + 1e-9))
        back = q.copy()
        back[:, d] = angles
        np.testing.assert_allclose(local_rotation(joint, back), local_rotation(joint, q), atol=1e-9)


def test_arm_ik_reaches_sampled_goals_within_limits() -> None:
    # Goals made by FK of random arm poses within limits: reachable by construction.
    rng = np.random.default_rng(1)
    n = 400
    q = np.zeros((n, len(SK.dofs)))
    sh, el = SK.joint("l_shoulder"), SK.joint("l_elbow")
    for j in (sh, el):
        d = list(SK.joints[j].dofs)
        q[:, d] = rng.uniform(SK.lower_rad[d], SK.upper_rad[d], (n, len(d)))
    root = np.tile([0.0, 0.0, 0.93], (n, 1))
    rot, pos = SK.fk(q, root, np.zeros(n))
    goal = SK.site("l_hand", rot, pos)
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("neutral", n), np.random.default_rng(0))
    hit = np.zeros(n, bool)
    for swivel in np.linspace(-1.5, 2.5, 9):  # the swivel that the original pose had is one of many
        solved = q.copy()
        top = rot[:, SK.upper_spine[-1]]
        toward = swivel_direction(pos[:, sh], goal, -top[:, :, 2], top[:, :, 1], np.full(n, swivel))
        upper, flex = two_bone(pos[:, sh], goal, toward, anim._upper_m, anim._lower_m, bend=1.0)
        d = list(SK.joints[sh].dofs)
        solved[:, d] = joint_angles(SK.joints[sh], np.swapaxes(rot[:, SK.joint("l_clavicle")], 1, 2) @ upper,
                                    SK.lower_rad[d], SK.upper_rad[d])
        e = SK.joints[el].dofs[0]
        solved[:, e] = np.clip(flex, SK.lower_rad[e], SK.upper_rad[e])
        solved[:, list(SK.joints[SK.joint("l_wrist")].dofs)] = 0.0
        assert np.all((solved >= SK.lower_rad - 1e-9) & (solved <= SK.upper_rad + 1e-9))
        r2, p2 = SK.fk(solved, root, np.zeros(n))
        hit |= np.linalg.norm(SK.site("l_hand", r2, p2) - goal, axis=1) < 0.005
    assert hit.mean() > 0.9, hit.mean()


def agents_of(preset: str, n: int) -> AgentModel:
    return AgentModel.from_presets([load_preset(preset)] * n, np.random.default_rng(0), load_physiology())


# -- walking -------------------------------------------------------------------------------

@pytest.mark.parametrize("style", STYLES)
def test_stance_foot_does_not_slip(style: str) -> None:
    _, frames = walk_frames(style, 8.0, dt_s=1 / 60)
    for side, stance in (("l", lambda t: 0.02 < t < 0.98), ("r", lambda t: -0.98 < t < -0.02)):
        runs, current = [], []
        for t, q, rot, pos in frames:
            foot = 0.5 * (SK.site(f"{side}_heel", rot, pos)[0] + SK.site(f"{side}_toe", rot, pos)[0])
            if stance(t):
                current.append(foot)
            elif current:
                runs.append(np.array(current))
                current = []
        slips = [np.linalg.norm(r.max(axis=0) - r.min(axis=0)) for r in runs[1:]]
        assert len(slips) >= 3 and max(slips) < 0.01, (side, slips)


def test_upper_spine_does_not_turn_with_the_pelvis() -> None:
    w, s = Walk(SK, 50), pure("neutral", 50)
    w.advance(DT_S, s, np.zeros((50, len(PARAMETERS))))
    q = w.pose(s)
    rng = np.random.default_rng(2)
    twisted = q.copy()
    # Pelvis rotations up to what the lower joints' limits can absorb together (4 x per-joint limit).
    for name, limit_rad in (("pelvis_yaw", 0.2), ("pelvis_pitch", 0.15), ("pelvis_roll", 0.12)):
        twisted[:, SK.dof(name)] = rng.uniform(-limit_rad, limit_rad, 50)
    left = curve(s.curves, w.phase)
    lower_style = np.column_stack([left[:, STYLE_DOFS.index(f"lower_spine_{a}")] for a in ("roll", "pitch", "yaw")])
    w.counter_rotate(twisted, lower_style)
    joint_i = SK.lower_spine[-1]
    a, _ = SK.fk(q, w.root_m, w.heading_rad)
    b, _ = SK.fk(twisted, w.root_m, w.heading_rad)
    np.testing.assert_allclose(a[:, joint_i], b[:, joint_i], atol=0.01)  # 0.01: small-angle composition
    assert np.abs(twisted[:, SK.dof("pelvis_yaw")] - q[:, SK.dof("pelvis_yaw")]).max() > 0.1  # it did twist


def test_right_arm_is_the_left_curve_shifted_by_pi() -> None:
    s = pure("happy")
    t = np.linspace(-1, 1, 41)
    c = np.repeat(s.curves, len(t), axis=0)
    right = curve(c, t, np.pi)
    arm = [STYLE_DOFS.index(d) for d in ("shoulder_pitch", "elbow_pitch")]
    a = c[0, arm, 1]  # angular frequency a of each curve: a shift of pi is t + pi / a
    for k, dof in enumerate(arm):
        np.testing.assert_allclose(right[:, dof], curve(c, t + np.pi / a[k])[:, dof], atol=1e-9)
    # In the walk: at t the right shoulder is where the left one is half a cycle later.
    w = Walk(SK, 2)
    w.phase = np.array([0.3, 0.3 + 1.0])
    q = w.pose(STYLE_FILES.blend(np.tile(np.eye(len(STYLES))[STYLES.index("happy")], (2, 1))))
    assert q[0, SK.dof("r_shoulder_pitch")] == pytest.approx(q[1, SK.dof("l_shoulder_pitch")], abs=1e-4)  # a = 3.1416
    assert q[0, SK.dof("l_shoulder_pitch")] != pytest.approx(q[0, SK.dof("r_shoulder_pitch")], abs=0.05)


def test_barycenter_of_one_pure_style_is_that_style() -> None:
    for k, _ in enumerate(STYLES):
        one = STYLE_FILES.blend(np.eye(len(STYLES))[[k]])
        np.testing.assert_allclose(one.curves[0], STYLE_FILES.curves[k])
        np.testing.assert_allclose(one.gait[0], STYLE_FILES.gait[k])
    half = STYLE_FILES.blend(np.array([[0.5, 0, 0.5, 0, 0]]))
    np.testing.assert_allclose(half.gait[0], (STYLE_FILES.gait[0] + STYLE_FILES.gait[2]) / 2)


def _measures(style: str) -> dict[str, float]:
    w, frames = walk_frames(style, 6.0)
    rows = [(rot, pos) for _, _, rot, pos in frames[60:]]
    top, pelvis = SK.upper_spine[-1], 0
    hand_out = [abs(SK.site("l_hand", r, p)[0, 1] - p[0, pelvis, 1]) for r, p in rows]
    hand_x = [SK.site("l_hand", r, p)[0, 0] - p[0, pelvis, 0] for r, p in rows]
    nose_drop = [SK.site("crown", r, p)[0, 2] - SK.site("nose", r, p)[0, 2] for r, p in rows]
    shoulder_fwd = [p[0, SK.joint("l_shoulder"), 0] - p[0, top, 0] for r, p in rows]
    return {"speed": w.root_m[0, 0] / 6.0, "hand_out": np.mean(hand_out), "swing": np.ptp(hand_x),
            "head_down": np.mean(nose_drop), "shoulders_forward": np.mean(shoulder_fwd),
            "elbow": np.mean([q[0, SK.dof("l_elbow_pitch")] for _, q, _, _ in frames])}


def test_sad_walk_is_closed_and_slow_happy_and_angry_differ() -> None:
    sad, neutral, happy, angry = (_measures(s) for s in ("sad", "neutral", "happy", "angry"))
    assert sad["speed"] < 0.7 * neutral["speed"] < happy["speed"]
    assert sad["hand_out"] < neutral["hand_out"]                       # arms close
    assert sad["swing"] < 0.5 * neutral["swing"] < happy["swing"]     # little arm swing
    assert sad["head_down"] > neutral["head_down"] + 0.02              # head lowered
    assert sad["shoulders_forward"] > neutral["shoulders_forward"] + 0.02
    assert angry["elbow"] > neutral["elbow"] + 0.3 and angry["hand_out"] > neutral["hand_out"]
    assert happy["head_down"] < neutral["head_down"]


def test_an_emotion_set_while_walking_restyles_the_walk_from_the_next_tick() -> None:
    # The animation reblends styles only when emotions change: a change must never be missed.
    rt = build("neutral", 2, seed=1, backend=None)
    walk = rt.animation.walk
    cadence = STYLE_FILES.gait[:, GAIT.index("cadence_hz")]

    def cadence_hz() -> np.ndarray:  # measured from how far the gait phase moves in one tick
        before = walk.phase.copy()
        rt.tick()
        return ((walk.phase - before) % 2.0) / rt.period_s

    for _ in range(5):
        rt.tick()
    neutral = cadence_hz()  # the neutral style's, scaled a little by the preset's tiredness (walk.yaml)
    assert neutral[0] == pytest.approx(neutral[1]) and neutral[0] == pytest.approx(
        cadence[STYLES.index("neutral")], rel=0.1)
    rt.agents.set(1, "sad", 1.0)
    # From the next tick the sad agent slows toward its style's pace (style weights and speed follow smoothly).
    first = cadence_hz()
    assert first[0] == pytest.approx(neutral[0], rel=1e-4) and first[1] < neutral[1] - 1e-5
    for _ in range(90):
        slowed = cadence_hz()
    assert slowed[1] < cadence[STYLES.index("sad")] * 1.05
    rt.agents.set(1, "sad", 0.0)
    for _ in range(90):
        back = cadence_hz()
    assert back[1] > slowed[1] + 0.1 and back[1] == pytest.approx(neutral[1], rel=0.05)


# -- actions and blending ----------------------------------------------------------------------

def _par(pid: int, agent: int, action: str, start_s: float, duration_s: float, hand: Resource) -> PAR:
    spec = CATALOG[action]
    alt = next(a for a in spec.alternatives if a & hand or not a & (Resource.LEFT_ARM | Resource.RIGHT_ARM))
    return PAR(id=pid, agent=agent, action=spec.index, queue=QueueName.SUBCONSCIOUS, duration_s=duration_s,
               priority=1.0, patience_s=5.0, urgency_per_s=0.0, alternatives=spec.alternatives, preferred=hand,
               queued_s=start_s, granted=alt, started_s=start_s)


HELD = [a.name for a, m in zip(CATALOG.actions, MOTIONS.by_action) if m.hand and len(m.hand.sites) == 1]


@pytest.mark.parametrize("side", ["l", "r"])
@pytest.mark.parametrize("action", HELD)
def test_hand_tracks_its_goal_on_a_moving_body(action: str, side: str) -> None:
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("neutral", 1), np.random.default_rng(0))
    par = _par(0, 0, action, 0.0, 4.0, Resource.LEFT_ARM if side == "l" else Resource.RIGHT_ARM)
    anim.start(par)
    hand = MOTIONS.by_action[CATALOG.index(action)].hand
    errors, crowns = [], []
    for k in range(1, int(4.0 / DT_S)):
        t = k * DT_S
        q, done = anim.pose(t, DT_S)
        rot, pos = SK.fk(q, *anim.root())
        j, offset = SK.sites[hand.site(0, side)]
        goal = pos[0, j] + rot[0, j] @ (offset + hand.offset(0, side))
        if 1.0 < t < 3.0:  # fully blended in
            errors.append(np.linalg.norm(SK.site(f"{side}_hand", rot, pos)[0] - goal))
            crowns.append(SK.site("crown", rot, pos)[0])
    crowns = np.array(crowns)
    assert np.ptp(crowns[:, 0]) > 1.0 and np.ptp(crowns[:, 2]) > 0.01  # the head travels and bobs
    assert max(errors) < 0.01, max(errors)


actions = st.sampled_from([a.name for a in CATALOG.actions])
stream = st.lists(st.tuples(st.integers(0, 2), actions, st.floats(0.0, 6.0), st.floats(0.3, 3.0), st.booleans()),
                  max_size=12)


@settings(max_examples=25, deadline=None)
@given(stream)
def test_targets_stay_within_limits_and_velocity_bounds(requests: list) -> None:
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("random", 3), np.random.default_rng(0))
    busy: dict[int, list[tuple[float, float, int]]] = {a: [] for a in range(3)}
    pending = []
    for pid, (agent, action, start_s, duration_s, right) in enumerate(sorted(requests, key=lambda r: r[2])):
        par = _par(pid, agent, action, start_s, duration_s, Resource.RIGHT_ARM if right else Resource.LEFT_ARM)
        # only what the scheduler could grant: no resource of an agent held twice at once
        if any(int(par.granted) & res and s < start_s + duration_s and start_s < e for s, e, res in busy[agent]):
            continue
        busy[agent].append((start_s, start_s + duration_s, int(par.granted)))
        pending.append(par)
    previous = None
    vmax = SK.max_velocity_rad_s * DT_S
    finished: list[int] = []
    expected = {p.id for p in pending if p.started_s + p.duration_s < 9.0 - 2 * DT_S}
    for k in range(1, int(9.0 / DT_S)):
        t = k * DT_S
        for par in [p for p in pending if p.started_s <= t]:
            pending.remove(par)
            anim.start(par)
        q, done = anim.pose(t, DT_S)
        finished += [p.id for p in done]
        assert np.all(np.isfinite(q))
        assert np.all((q >= SK.lower_rad - 1e-9) & (q <= SK.upper_rad + 1e-9))
        if previous is not None:
            assert np.all(np.abs(q - previous) <= vmax + 1e-9)
        previous = q
    assert len(finished) == len(set(finished)) and expected <= set(finished)  # each reported once, on time


def test_look_around_points_the_head_at_its_objects() -> None:
    # §4.2 look-at: the head's forward axis (its frame's +x, toward the nose), from FK of the output joint
    # targets, must point at each glance's object while the agent walks past: a bench low on the left first,
    # then a sign high on the right. Both off to the side and off the eye line, so a flipped yaw or pitch shows.
    objects = {"bench": np.array([8.0, 4.0, 0.5]), "sign": np.array([8.0, -4.0, 2.6])}
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("neutral", 1), np.random.default_rng(0),
                         objects=objects)
    head = SK.joint("head")
    glance_s = 2.0  # a 4 s look_around with two objects: the bench for the first 2 s, the sign for the next
    errors: dict[str, list[float]] = {"bench": [], "sign": []}
    for k in range(1, int(4.2 / DT_S)):
        t = k * DT_S
        if k == 1:
            par = _par(0, 0, "look_around", t, 2 * glance_s, Resource(0))
            par.objects = ("bench", "sign")
            anim.start(par)
        q, _ = anim.pose(t, DT_S)
        rot, pos = SK.fk(q, *anim.root())
        forward = rot[0, head] @ [1.0, 0.0, 0.0]
        looking = "bench" if 0.8 < t < glance_s else "sign" if glance_s + 0.8 < t < 2 * glance_s else None
        if looking:  # blended in, the gaze shifted
            to = objects[looking] - pos[0, head]
            yaw = wrap_angle(np.arctan2(to[1], to[0]) - anim.root()[1][0])  # from the walking direction, left +
            rise = np.arctan2(to[2], np.hypot(to[0], to[1]))
            assert (yaw > 0.3 and rise < -0.1) if looking == "bench" else (yaw < -0.3 and rise > 0.1)
            errors[looking].append(np.arccos(np.clip(forward @ to / np.linalg.norm(to), -1.0, 1.0)))
    for name, e in errors.items():
        assert len(e) > 20 and max(e) < np.radians(2.0), (name, np.degrees(max(e)))


def test_blend_goes_from_walking_to_the_action_and_back() -> None:
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("neutral", 2), np.random.default_rng(0))
    elbow = SK.dof("l_elbow_pitch")
    gap, completed_at = [], None
    for k in range(1, int(4.0 / DT_S)):
        t = k * DT_S
        if k == round(1.0 / DT_S):
            anim.start(_par(0, 0, "scratch_head", t, 2.0, Resource.LEFT_ARM))
        q, done = anim.pose(t, DT_S)
        gap.append(abs(q[0, elbow] - q[1, elbow]))  # agent 1 walks the same, without the action
        if done:
            completed_at = t
    gap = np.array(gap)
    times = np.arange(1, len(gap) + 1) * DT_S
    speed, _ = CATALOG["scratch_head"].manner.factors(anim.agents.params[0])
    back_s = 3.0 + MOTIONS.transition_s / speed  # it blends out once it has completed, at the agent's pace
    assert gap[times < 1.0].max() < 1e-9                      # identical before
    assert gap[(times > 1.6) & (times < 2.9)].min() > 0.8     # fully scratching in the middle
    assert gap[times > back_s + DT_S].max() < 1e-6            # back to the walk after
    assert gap[(times > 3.0) & (times < back_s)].max() > 0.1  # ... smoothly, not at once
    assert completed_at == pytest.approx(3.0, abs=DT_S)       # reported when its duration ends


def test_an_action_blends_into_the_next_without_returning_to_the_walk() -> None:
    # §4.2: look_down holds the head down; the moment it completes, yawn takes the head back. The head
    # must go from the one pose to the other directly: at the handover it is still looking down, not at the
    # walking pitch (agent 1 walks the same without actions), and from there it moves steadily to the yawn.
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents_of("neutral", 2), np.random.default_rng(0))
    pitch = [SK.dof("neck_pitch"), SK.dof("head_pitch")]  # the head's pitch is shared by the two
    head = SK.dof_indices((SK.joint("neck"), SK.joint("head")))
    vmax = SK.max_velocity_rad_s * DT_S
    times, mine, walking, steps = [], [], [], []
    yawn_s = previous = None
    for k in range(1, int(5.0 / DT_S)):
        t = k * DT_S
        if k == 15:
            anim.start(_par(0, 0, "look_down", t, 2.0, Resource(0)))
        if yawn_s is not None and t == pytest.approx(yawn_s):
            anim.start(_par(1, 0, "yawn", t, 2.0, Resource.LEFT_ARM))
        q, done = anim.pose(t, DT_S)
        if any(p.id == 0 for p in done):
            yawn_s = t + DT_S  # the next tick, as the loop would start it once look_down's head is free
        if previous is not None:
            steps.append(np.abs(q[0] - previous[0]))
        previous = q.copy()
        times.append(t)
        mine.append(q[0, pitch].sum())
        walking.append(q[1, pitch].sum())
    times, mine, walking, steps = np.array(times), np.array(mine), np.array(walking), np.array(steps)
    assert yawn_s == pytest.approx(0.5 + 2.0 + DT_S)  # look_down ran 0.5 s to 2.5 s
    down = mine[(times > 1.5) & (times < 2.4)].mean()   # look_down's held pitch
    back = mine[(times > 3.5) & (times < 4.4)].mean()   # yawn's
    walk = walking.mean()
    assert np.ptp(walking) < 1e-6 and down > walk + 0.3 > walk > back + 0.3  # the three are far apart
    handover = (times > 2.0) & (times <= yawn_s + 1e-9)
    assert np.abs(mine[handover] - down).max() < 0.02    # still looking down when the yawn takes over
    speed, _ = CATALOG["yawn"].manner.factors(anim.agents.params[0])
    crossing = (times >= yawn_s) & (times <= yawn_s + MOTIONS.transition_s / speed + 2 * DT_S)
    assert np.all(np.diff(mine[crossing]) <= 1e-9)       # then on to the yawn without a stop or a turn back
    assert mine[crossing][-1] == pytest.approx(back, abs=0.01)
    assert np.all(steps <= vmax + 1e-9)                  # continuous within the velocity limits
    assert np.all(steps[:, head] <= 0.5 * vmax[head])    # and smoothly: the head never rides the limit


def _scratch_series(presets: tuple[str, ...], styles, seconds: float = 9.0) -> np.ndarray:
    """Left arm joint targets (ticks, agents, 4: shoulder pitch/roll/yaw, elbow) rad of one long
    scratch_head per agent (one agent per preset), from 1.5 s on: blended in."""
    agents = AgentModel.from_presets([load_preset(p) for p in presets], np.random.default_rng(0), load_physiology())
    anim = BodyAnimation(SK, styles, MOTIONS, CATALOG, agents, np.random.default_rng(0))
    for a in range(len(presets)):
        anim.start(_par(a, a, "scratch_head", DT_S, seconds + 1.0, Resource.LEFT_ARM))
    arm = [SK.dof(f"l_{d}") for d in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch")]
    series = np.array([anim.pose(k * DT_S, DT_S)[0][:, arm] for k in range(1, int(seconds / DT_S))])
    return series[int(1.5 / DT_S):]


def _key_cycle_s(x: np.ndarray) -> float:
    """The dominant period (s) of joint targets x (ticks, dofs): the peak of their summed spectra."""
    n = 8192  # zero-padded: a fine frequency grid
    spectrum = np.abs(np.fft.rfft(x - x.mean(axis=0), n=n, axis=0)).sum(axis=1)
    return 1.0 / np.fft.rfftfreq(n, DT_S)[1:][spectrum[1:].argmax()]


def test_a_sad_head_scratch_is_slower_and_smaller_than_an_angry_one() -> None:
    # §3.3: the agent's parameters set the manner of its actions. Measured from the output joint targets:
    # the period of the arm's key cycle (two keys) and the arm's joint excursion (5-95 percentile range,
    # summed over its DOFs). Both agents walk in the neutral style, so that only the manner differs: the
    # angry walk's posture by itself puts this scratch's second key past a shoulder limit, where the IK
    # solution jumps and the arm swings wide whatever the manner.
    series = _scratch_series(("sad", "angry"), pure("neutral", len(STYLES)))
    sad, angry = series[:, 0], series[:, 1]

    def excursion(x: np.ndarray) -> float:
        return float(np.sum(np.percentile(x, 95, axis=0) - np.percentile(x, 5, axis=0)))

    assert _key_cycle_s(sad) > 1.5 * _key_cycle_s(angry)  # slower: 1.09 s against 0.39 s as configured
    assert excursion(sad) < 0.75 * excursion(angry)       # smaller: keys spread 0.61 against 1.05 times


def test_the_manner_sets_how_far_and_how_fast_the_head_bows() -> None:
    # §3.3 for a held pose: look_down's pitch scales with the amplitude (configured deeper when sad) and its
    # blend in with the speed (slower when sad). Measured from the head's pitch targets, own walks.
    agents = AgentModel.from_presets([load_preset("sad"), load_preset("angry")], np.random.default_rng(0),
                                     load_physiology())
    anim = BodyAnimation(SK, STYLE_FILES, MOTIONS, CATALOG, agents, np.random.default_rng(0))
    for a in (0, 1):
        anim.start(_par(a, a, "look_down", DT_S, 3.0, Resource(0)))
    pitch = [SK.dof("neck_pitch"), SK.dof("head_pitch")]
    series = np.array([anim.pose(k * DT_S, DT_S)[0][:, pitch].sum(axis=1) for k in range(1, int(2.5 / DT_S))])
    start, held = series[0], series[-1]

    def rise_s(a: int) -> float:  # from 10% to 90% of the way
        way = (series[:, a] - start[a]) / (held[a] - start[a])
        return float((np.argmax(way >= 0.9) - np.argmax(way >= 0.1)) * DT_S)

    assert held[0] > held[1] + 0.15          # sad bows deeper: 0.74 against 0.48 rad as configured
    assert rise_s(0) > 1.5 * rise_s(1)       # and more slowly: 0.74 s against 0.34 s of blend


# -- BVH ------------------------------------------------------------------------------------

def test_bvh_reads_back_in_an_independent_parser(tmp_path) -> None:
    import bvhio  # an independent BVH reader from PyPI

    from runtime.output.bvh import write_bvh
    rng = np.random.default_rng(5)
    frames = 12
    q = rng.uniform(SK.lower_rad, SK.upper_rad, (frames, len(SK.dofs))) * 0.7
    root = np.column_stack([np.linspace(0, 2, frames), np.zeros(frames), np.full(frames, 0.9)])
    heading = np.linspace(0.0, 0.8, frames)
    path = tmp_path / "motion.bvh"
    write_bvh(path, SK, q, root, heading, DT_S)
    hierarchy = bvhio.readAsHierarchy(str(path))
    joints = {j.Name: j for j, *_ in hierarchy.layout()}
    assert set(joints) == {j.name for j in SK.joints}
    assert len(hierarchy.Keyframes) == frames
    assert bvhio.readAsBvh(str(path)).FrameTime == pytest.approx(DT_S, abs=1e-6)
    rot, pos = SK.fk(q, root, heading)
    for f in (0, 5, 11):
        hierarchy.loadPose(f)
        for j, joint in enumerate(SK.joints):
            p = joints[joint.name].PositionWorld
            ours = pos[f, j] * 100  # amble x, y, z -> BVH Z, X, Y, in cm
            np.testing.assert_allclose([p.x, p.y, p.z], [ours[1], ours[2], ours[0]], atol=0.05, err_msg=joint.name)


def test_the_head_follows_an_oncoming_pedestrian_as_it_passes() -> None:
    # Issue 13: two walkers approach each other 1.2 m apart across; agent 0's look_around chooses agent 1
    # (only pedestrians weigh here) and its head, from FK of the output joint targets, keeps pointing at
    # agent 1's head as that moves: within a few degrees while it is in front, turning well to the side as
    # it comes level. A look at the point where agent 1 was when the look started would fall behind.
    near = replace(MOTIONS.by_action[CATALOG["look_around"].index].look.near, object_weight=0.0,
                   glance_weight=0.0)
    motions = replace(MOTIONS, by_action=tuple(replace(m, look=replace(m.look, near=near)) if m.look else m
                                               for m in MOTIONS.by_action))
    anim = BodyAnimation(SK, STYLE_FILES, motions, CATALOG, agents_of("neutral", 2), np.random.default_rng(0),
                         start_m=np.array([[0.0, 0.0, 0.0], [8.0, 1.2, 0.0]]), heading_rad=np.array([0.0, np.pi]))
    head = SK.joint("head")
    errors, turns = [], []
    par = None
    for k in range(1, int(4.0 / DT_S)):
        t = k * DT_S
        if k == 15:  # both under way
            par = _par(0, 0, "look_around", t, 3.4, Resource(0))
            anim.start(par)
        q, _ = anim.pose(t, DT_S)
        rot, pos = SK.fk(q, *anim.root())
        to = pos[1, head] - pos[0, head]
        bearing = wrap_angle(np.arctan2(to[1], to[0]) - anim.root()[1][0])
        if par is not None and t > par.started_s + 0.8 and t < par.started_s + par.duration_s and bearing < 0.9:
            forward = rot[0, head] @ [1.0, 0.0, 0.0]  # the head's forward axis, toward the nose
            errors.append(np.arccos(np.clip(forward @ to / np.linalg.norm(to), -1.0, 1.0)))
            turns.append(np.arctan2(forward[1], forward[0]) - anim.root()[1][0])
    assert par.looked_at == ("agent 1",)
    assert len(errors) > 30 and max(errors) < np.radians(3.0), np.degrees(max(errors))
    assert max(turns) > 0.8  # the head really turned toward it as it came level (rad, left of the heading)
