"""The simulated puppet (sim/): URDF, the pybullet backend, scenes, rendering, and the CLI end to end.

Everything runs real pybullet in DIRECT mode; the URDF is also read by an independent
parser (yourdfpy). The puppet is the reduced body (configs/bodies/puppet_reduced.yaml, the
default) or the full canonical skeleton (``puppet``); tests that hold for both run on both.
Stated tolerances: a held target is tracked within 0.01 rad (on the reduced body: the
mapped target); a joint never moves faster than its velocity limit plus 5 % (and 0.05
rad/s); the stance foot of a walking puppet slides less than 20 mm/s on average; during
the walk the reduced body's hands and head are within 10 mm of where the canonical
skeleton puts them.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
import yourdfpy

from drivers.conformance import check_backend
from drivers.registry import make
from runtime import build
from runtime.base.errors import AmbleError
from runtime.body.skeleton import load_body
from sim.backend import SimBackend
from sim.puppet import Puppet, load_puppet
from sim.render import Renderer, place_labels
from sim.scene import _TILE_M, build as scene_build, load_scene
from sim.urdf import puppet_urdf

SKELETON = load_body()
DOFS = SKELETON.dofs
LO = np.array([d.min_rad for d in DOFS])
HI = np.array([d.max_rad for d in DOFS])
TRACK_RAD = 0.01
VELOCITY_MARGIN = 1.05, 0.05  # relative, absolute rad/s
SLIP_M_S = 0.02
REDUCED_OFF_M = 0.01
BODIES = ("puppet_reduced", "puppet")


@pytest.fixture(params=BODIES)
def puppet(request: pytest.FixtureRequest):
    backend = SimBackend(body=request.param)
    backend.open(DOFS, 1, 1 / 30)
    yield backend
    backend.close()


def _urdf(tmp_path: Path, puppet: Puppet) -> Path:
    path = tmp_path / f"{puppet.name}.urdf"
    path.write_text(puppet_urdf(puppet.skeleton, puppet.physique), encoding="utf-8")
    return path


# -- URDF -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("body", BODIES)
def test_urdf_matches_the_config_in_an_independent_parser(tmp_path: Path, body: str) -> None:
    puppet = load_puppet(body)
    skeleton, physique = puppet.skeleton, puppet.physique
    path = _urdf(tmp_path, puppet)
    assert max(len(line) for line in path.read_text().splitlines()) < 8192  # pybullet breaks longer lines
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    assert robot.validate(), robot._errors
    joints = robot.robot.joints
    assert [j.name for j in joints] == list(skeleton.names)  # one revolute joint per DOF, in skeleton order
    assert {j.type for j in joints} == {"revolute"}
    owner = {d: joint.name for joint in skeleton.joints for d in joint.dofs}
    for k, (j, spec) in enumerate(zip(joints, skeleton.dofs)):
        assert j.limit.lower == pytest.approx(spec.min_rad) and j.limit.upper == pytest.approx(spec.max_rad)
        assert j.limit.velocity == pytest.approx(spec.max_velocity_rad_s)
        assert j.limit.effort == pytest.approx(physique.effort_nm[owner[k]])
    # Multi-DOF joints chain through light links; every skeleton joint ends on a link of its own name.
    links = {link.name for link in robot.robot.links}
    assert {j.name for j in skeleton.joints} <= links
    assert len(links) == len(joints) + 1  # plus the root
    shaped = [link.name for link in robot.robot.links if link.visuals]
    for part in ("head", "pelvis", "l_shoulder", "r_elbow", "l_wrist", "r_hip", "l_knee", "r_ankle"):
        assert part in shaped
    assert {skeleton.joints[j].name for j in skeleton.spine} <= set(shaped)  # the torso's slabs
    # The same body whatever its joints: every segment's mass is there.
    mass_kg = sum(link.inertial.mass for link in robot.robot.links)
    light_kg = sum(link.inertial.mass for link in robot.robot.links if not link.visuals)
    assert mass_kg - light_kg == pytest.approx(sum(load_puppet("puppet").physique.mass_kg.values()), rel=1e-5)


def test_the_reduced_body_is_the_canonical_one_with_its_spine_in_three_joints() -> None:
    puppet = load_puppet("puppet_reduced")
    assert len(puppet.joints) == 46 and len(puppet.canonical.dofs) == 88
    assert [puppet.skeleton.joints[j].name for j in puppet.skeleton.spine] == \
        ["spine_lower", "spine_middle", "spine_upper"]
    names = puppet.canonical.names
    mapping = puppet.map(names)
    q = np.random.default_rng(2).uniform(LO, HI, (3, len(DOFS)))
    body = mapping(q)
    low = [names.index(f"spine{k}_pitch") for k in range(4)]
    np.testing.assert_allclose(body[:, puppet.skeleton.dof("spine_lower_pitch")], q[:, low].sum(axis=1))
    for name in ("pelvis_yaw", "l_knee_pitch", "r_ankle_roll", "head_pitch", "l_shoulder_yaw", "r_wrist_roll"):
        np.testing.assert_array_equal(body[:, puppet.skeleton.dof(name)], q[:, names.index(name)])  # one to one
    spec = puppet.joints[puppet.skeleton.dof("spine_upper_yaw")]
    assert spec.max_rad == pytest.approx(7 * 0.06) and spec.max_velocity_rad_s == pytest.approx(7 * 1.0)
    assert mapping.missing == () and mapping.unused == ()


def test_the_reduced_body_stands_and_walks_where_the_canonical_skeleton_does() -> None:
    """At rest every joint the two share is in the same place; during a walk (six styles, 20 s) the hands, the
    crown and the chest stay within REDUCED_OFF_M of the canonical skeleton's, and the feet exactly."""
    puppet = load_puppet("puppet_reduced")
    reduced, canonical = puppet.skeleton, puppet.canonical
    shared = [j.name for j in reduced.joints if j.name in {c.name for c in canonical.joints}]
    zero = np.zeros((1, 3)), np.zeros(1)
    _, at_rest = canonical.fk(np.zeros((1, len(canonical.dofs))), *zero)
    _, reduced_at_rest = reduced.fk(np.zeros((1, len(reduced.dofs))), *zero)
    for name in shared:
        np.testing.assert_allclose(reduced_at_rest[0, reduced.joint(name)], at_rest[0, canonical.joint(name)],
                                   atol=1e-12, err_msg=name)
    rt = build("happy,sad,angry,worried,speaker,neutral", 6, seed=1, backend=None)
    q, roots, headings = [], [], []
    for _ in range(600):
        rt.tick()
        root, heading = rt.animation.root()
        q.append(rt.targets_rad.copy()), roots.append(root.copy()), headings.append(heading.copy())
    q, root, heading = np.concatenate(q), np.concatenate(roots), np.concatenate(headings)
    rot_c, pos_c = canonical.fk(q, root, heading)
    rot_r, pos_r = reduced.fk(puppet.map(canonical.names)(q), root, heading)
    for site in ("l_hand", "r_hand", "crown", "chest", "l_heel", "r_toe"):
        off_m = np.linalg.norm(reduced.site(site, rot_r, pos_r) - canonical.site(site, rot_c, pos_c), axis=1)
        assert off_m.max() < (1e-9 if site in ("l_heel", "r_toe") else REDUCED_OFF_M), (site, off_m.max())


def test_a_bad_reduced_body_is_refused_naming_file_and_key(tmp_path: Path) -> None:
    for merge, message in (("{a: [spine0, spine2]}", "the child of spine0"),
                           ("{a: [spine0, elbow]}", "a joint of the canonical skeleton"),
                           ("{a: [spine0, spine1], b: [spine1, spine2]}", "not merged already"),
                           ("{neck: [spine0, spine1]}", "not a canonical joint's"),
                           ("{a: [l_shoulder, l_elbow]}", "with the DOFs of l_shoulder"),
                           ("{a: [spine3]}", "at least two")):
        path = tmp_path / "bad.yaml"
        path.write_text(f"body: puppet\nmerge: {merge}\n", encoding="utf-8")
        with pytest.raises(AmbleError, match=f"bad.yaml: merge.*{message}"):
            SimBackend(body=path)


def test_a_bad_position_gain_is_refused_naming_file_and_key(tmp_path: Path) -> None:
    shipped = (Path(__file__).parents[2] / "configs/bodies/puppet_physique.yaml").read_text(encoding="utf-8")
    for bad, key in (("l_knee: 1.5", "motor.position_gain_per_joint.l_knee"),
                     ("l_toe: 0.9", "motor.position_gain_per_joint.l_toe")):
        path = tmp_path / "bad_physique.yaml"
        path.write_text(shipped.replace("l_knee: 0.9", bad, 1), encoding="utf-8")
        with pytest.raises(AmbleError, match=f"bad_physique.yaml: {key}: expected"):
            SimBackend(physique=path)


@pytest.mark.parametrize("body", BODIES)
def test_urdf_loads_in_pybullet_with_the_skeletons_kinematics(tmp_path: Path, body: str) -> None:
    puppet = load_puppet(body)
    skeleton = puppet.skeleton
    lo, hi, _ = (np.array(a) for a in zip(*[(d.min_rad, d.max_rad, 0) for d in skeleton.dofs]))
    client = pb.connect(pb.DIRECT)
    try:
        body_id = pb.loadURDF(str(_urdf(tmp_path, puppet)), useFixedBase=True, physicsClientId=client)
        info = [pb.getJointInfo(body_id, i, physicsClientId=client) for i in range(pb.getNumJoints(body_id, client))]
        index = {row[1].decode(): row[0] for row in info}  # pybullet numbers the links depth first
        assert sorted(index) == sorted(skeleton.names) and len(info) == len(skeleton.dofs)
        order = [index[name] for name in skeleton.names]
        assert all(info[i][2] == pb.JOINT_REVOLUTE for i in order)
        np.testing.assert_allclose([info[i][8] for i in order], lo)
        np.testing.assert_allclose([info[i][9] for i in order], hi)
        # Random angles: pybullet's link frames are Skeleton.fk's (axes, signs, order, offsets).
        q = np.random.default_rng(3).uniform(lo, hi)
        for i, angle in zip(order, q):
            pb.resetJointState(body_id, i, angle, physicsClientId=client)
        root, yaw = np.array([[1.0, -2.0, 0.9]]), np.array([0.6])
        pb.resetBasePositionAndOrientation(body_id, root[0].tolist(), pb.getQuaternionFromEuler((0, 0, 0.6)),
                                           physicsClientId=client)
        rot, pos = skeleton.fk(q[None], root, yaw)
        link = {row[12].decode(): row[0] for row in info}
        for j, joint in enumerate(skeleton.joints):
            state = pb.getLinkState(body_id, link[joint.name], computeForwardKinematics=True, physicsClientId=client)
            np.testing.assert_allclose(state[4], pos[0, j], atol=1e-5)
            np.testing.assert_allclose(np.reshape(pb.getMatrixFromQuaternion(state[5]), (3, 3)), rot[0, j], atol=1e-5)
    finally:
        pb.disconnect(client)


def test_the_reduced_body_looks_the_same(tmp_path: Path) -> None:
    """Every shape of the full puppet is on the reduced one, the same size at the same place (standing at rest)."""
    client = pb.connect(pb.DIRECT)
    try:
        seen = []
        for body in BODIES:
            body_id = pb.loadURDF(str(_urdf(tmp_path, load_puppet(body))), useFixedBase=True, physicsClientId=client)
            shapes = []
            for row in pb.getVisualShapeData(body_id, physicsClientId=client):
                link, kind, dims, at = row[1], row[2], row[3], row[5]
                if link < 0:
                    frame = pb.getBasePositionAndOrientation(body_id, physicsClientId=client)
                else:
                    frame = pb.getLinkState(body_id, link, computeForwardKinematics=True, physicsClientId=client)[4:6]
                world = pb.multiplyTransforms(frame[0], frame[1], at, row[6])[0]
                shapes.append((kind, *np.round(dims, 5), *np.round(world, 5)))
            seen.append(sorted(shapes))
        assert len(seen[0]) == len(seen[1]) > 40
        np.testing.assert_allclose(np.array(seen[0]), np.array(seen[1]), atol=1e-5)
    finally:
        pb.disconnect(client)


# -- the backend ----------------------------------------------------------------------------------
def _mapped(backend: SimBackend, target_rad: np.ndarray) -> np.ndarray:
    """What the body's joints should reach for canonical targets (n, 88): the mapped targets, (n, n_body)."""
    return backend.puppet.map(SKELETON.names)(target_rad)


def test_the_backend_tracks_held_targets(puppet: SimBackend) -> None:
    """Canonical targets held: the body's joints (on the reduced body, the sums) reach what they map to."""
    target = np.clip(np.clip(0.0, LO, HI) + np.random.default_rng(5).uniform(-0.3, 0.3, len(DOFS)), LO, HI)
    for _ in range(45):  # 1.5 s
        puppet.write(target[None])
        puppet.advance(1 / 30)
    state = puppet.read()
    assert state.position_rad.shape == (1, len(puppet.joints))
    error = np.abs(state.position_rad[0] - _mapped(puppet, target[None])[0])
    assert error.max() < TRACK_RAD, f"{puppet.joints[int(np.argmax(error))].name} off by {error.max():.4f} rad"
    assert np.abs(state.velocity_rad_s).max() < 0.05


def test_the_backend_respects_velocity_limits(puppet: SimBackend) -> None:
    """Targets anywhere in every joint's range, held 1 s each; speeds measured (pybullet's and finite differences).

    Known limit of the full puppet, not tested: all 17 spine joints driven to the same limit at once (a
    78 degree curl no motion asks for) lets reaction torques whip single spine joints past their limit.
    """
    rng = np.random.default_rng(11)
    vmax = np.array([j.max_velocity_rad_s for j in puppet.joints])
    worst_ratio, last = 0.0, puppet.read().position_rad[0]
    for _ in range(4):
        target = rng.uniform(LO, HI)
        for _ in range(30):
            puppet.write(target[None])
            puppet.advance(1 / 30)
            state = puppet.read()
            moved = np.abs(state.position_rad[0] - last) * 30
            last = state.position_rad[0]
            speed = np.maximum(np.abs(state.velocity_rad_s[0]), moved)
            worst_ratio = max(worst_ratio, float(np.max(speed / (vmax * VELOCITY_MARGIN[0] + VELOCITY_MARGIN[1]))))
        assert np.abs(last - _mapped(puppet, target[None])[0]).max() < TRACK_RAD  # and it got there
    assert worst_ratio <= 1.0, f"a joint moved at {worst_ratio:.2f} of its limit plus margin"


def test_the_backend_closes_cleanly(puppet: SimBackend) -> None:
    client = puppet.client
    puppet.close()
    puppet.close()
    assert not pb.getConnectionInfo(client)["isConnected"]
    with pytest.raises(AmbleError, match="not open"):
        puppet.read()


def test_the_control_period_must_be_a_whole_number_of_physics_steps() -> None:
    backend = SimBackend()
    with pytest.raises(AmbleError, match=r"0\.01 s \(100 Hz\).*physics step 0\.00416667 s \(240 Hz\)"):
        backend.open(DOFS, 1, 0.01)
    assert backend.client is None


def test_the_sim_backend_conforms() -> None:
    """The reduced body on its own joints (as a servo rig is checked on its own), and the full puppet."""
    check_backend(lambda: make("sim", joint_space="body"), SimBackend().joints, dt_s=1 / 30)
    check_backend(lambda: make("sim", body="puppet"), DOFS, dt_s=1 / 30)


def test_puppets_walk_in_one_world_with_little_stance_foot_slip() -> None:
    backend = SimBackend(scene="plain")
    rt = build("neutral", 2, seed=4, backend=backend).open()
    try:
        for _ in range(90):
            rt.tick()
        assert len(backend.bodies) == 2
        np.testing.assert_allclose(backend.roots_m(), rt.animation.root()[0])
        slip = backend.slip()
    finally:
        backend.close()
    assert slip.walking_m_s > 0.8 and slip.stance_s > 2.0
    assert slip.mean_m_s < SLIP_M_S, backend.status()


def test_ten_pedestrians_on_the_sidewalk_keep_their_feet_planted_at_its_physics_rate() -> None:
    """The sidewalk's lower physics rate (configs/scenes/sidewalk.yaml) holds issue 13's bound: 10 mm/s."""
    rt = build("happy,sad,angry,worried,neutral", 10, seed=1, scene="sidewalk", backend="sim").open()
    try:
        assert rt.backend.physics_hz < 240
        for _ in range(90):
            rt.tick()
        slip = rt.backend.slip()
    finally:
        rt.close()
    assert slip.stance_s > 10.0 and slip.walking_m_s > 0.8
    assert slip.mean_m_s < 0.01, rt.backend.status()


@pytest.mark.parametrize("slide_m_s", [0.0, 0.1])
def test_the_slip_meter_measures_a_foot_made_to_slide(slide_m_s: float) -> None:
    """A puppet standing straight whose base is carried along at a known speed: both feet slide with it."""
    backend = SimBackend(scene="plain")
    dt_s = 1 / 30
    backend.open(DOFS, 1, dt_s)
    try:
        standing = np.zeros((1, len(DOFS)))
        for k in range(90):
            backend.set_root(np.array([[slide_m_s * k * dt_s, 0.0, SKELETON.standing_height_m]]), np.zeros(1))
            backend.write(standing)
            backend.advance(dt_s)
        slip = backend.slip()
    finally:
        backend.close()
    assert slip.stance_s > 1.0
    assert slip.mean_m_s == pytest.approx(slide_m_s, abs=0.01)


def test_sad_and_happy_pedestrians_move_differently_in_the_sim() -> None:
    """What a watcher sees, measured on the simulated bodies: the sad one walks slower, head and chest lowered.

    Distance walked is measured in pybullet, from the puppet's soles (``feet_m``: the ankle links' world
    poses), not read back from the root the walk commanded (``roots_m`` is that command): a sim that left
    the puppets standing while reporting the commanded root would pass a root-based test. The midpoint of
    the two soles stays within half a step (< 0.4 m) of the pelvis, so it must also agree with the
    commanded distance that closely."""
    measured = {}
    for preset in ("sad", "happy"):
        backend = SimBackend()
        rt = build(preset, 1, seed=2, backend=backend).open()
        try:
            start_m = backend.feet_m()[0].mean(axis=0)  # (3,) between the soles, standing at rest
            commanded_start_m = rt.animation.root()[0][0].copy()
            for _ in range(60):
                rt.tick()
            walked_m = float(np.linalg.norm((backend.feet_m()[0].mean(axis=0) - start_m)[:2]))
            commanded_m = float(np.linalg.norm((rt.animation.root()[0][0] - commanded_start_m)[:2]))
            assert abs(walked_m - commanded_m) < 0.4, \
                f"{preset}: the feet went {walked_m:.2f} m, the walk commanded {commanded_m:.2f} m"
            q = backend.read().position_rad[0]
            measured[preset] = (walked_m, q[backend.skeleton.dof("neck_pitch")] + q[backend.skeleton.dof("head_pitch")])
        finally:
            backend.close()
    assert measured["happy"][0] > 1.0                                # distance walked in 2 s, m
    assert measured["sad"][0] < 0.75 * measured["happy"][0]
    assert measured["sad"][1] > measured["happy"][1] + 0.2           # head bowed, rad


# -- kinematic pedestrians -----------------------------------------------------------------------
def test_kinematic_pedestrians_read_back_their_targets_and_leave_nothing_to_simulate() -> None:
    backend = SimBackend(scene="plain", physical=1)
    backend.open(DOFS, 3, 1 / 30)
    try:
        c = backend.client
        rng = np.random.default_rng(7)
        target = np.clip(rng.uniform(-0.3, 0.3, (3, len(DOFS))), LO, HI)
        for _ in range(45):
            backend.write(target)
            backend.advance(1 / 30)
        state = backend.read()
        mapped = np.clip(_mapped(backend, target), backend._lo, backend._hi)
        np.testing.assert_allclose(state.position_rad[1:], mapped[1:], atol=1e-9)  # exactly where they were put
        assert np.abs(state.position_rad[0] - mapped[0]).max() < TRACK_RAD  # the physical one, as it tracks
        # The world's joints are the physical pedestrian's alone: the others cost the solver nothing.
        joints = [pb.getNumJoints(pb.getBodyUniqueId(i, c), c) for i in range(pb.getNumBodies(c))]
        assert sum(joints) == len(backend.joints) and len(backend.bodies) == 1
        assert backend.feet_m().shape == (1, 2, 3)
        assert "physical: agent 0, the other 2 posed kinematically" in backend.status()
    finally:
        backend.close()


def test_a_kinematic_pedestrian_is_where_its_puppet_would_be_and_looks_the_same() -> None:
    """The same random pose, set exactly on a physical puppet's joints and given to a kinematic one at the same
    place: each segment of the kinematic one has its link's world frame, and the two frames rendered agree."""
    q = np.clip(np.random.default_rng(9).uniform(-0.4, 0.4, len(DOFS)), LO, HI)[None]
    frames, images = [], []
    for physical in (None, 0):
        backend = SimBackend(scene="plain", physical=physical)
        backend.open(DOFS, 1, 1 / 30)
        try:
            c = backend.client
            backend.write(q)  # rate-limited from rest: what it gives is the pose both get
            body_q = np.clip(_mapped(backend, backend._written), backend._lo, backend._hi)[0]
            root_m, heading_rad = np.array([[1.0, -0.5, 0.95]]), np.array([2.5])
            backend.set_root(root_m, heading_rad)
            backend._target = body_q[None]
            backend._pose_kinematic()
            if physical is None:
                pb.resetBasePositionAndOrientation(backend.bodies[0], root_m[0].tolist(),
                                                   pb.getQuaternionFromEuler((0.0, 0.0, 2.5)), physicsClientId=c)
                for i, angle in zip(backend._index, body_q):
                    pb.resetJointState(backend.bodies[0], i, angle, physicsClientId=c)
                link = {pb.getJointInfo(backend.bodies[0], i, c)[12].decode(): i
                        for i in range(pb.getNumJoints(backend.bodies[0], c))}
                frames.append({j: pb.getLinkState(backend.bodies[0], link[backend.skeleton.joints[j].name],
                                                  computeForwardKinematics=True, physicsClientId=c)[4:6]
                               for j, joint in enumerate(backend.skeleton.joints)
                               if backend.physique.shapes.get(joint.name)})
            else:
                frames.append({j: pb.getBasePositionAndOrientation(body, c) for j, body in backend._shown[0]})
            images.append(Renderer(backend, (320, 240)).frame().astype(int))
        finally:
            backend.close()
    assert frames[0].keys() == frames[1].keys() and len(frames[0]) == 20
    for j, (at, turn) in frames[0].items():
        np.testing.assert_allclose(frames[1][j][0], at, atol=1e-6)
        np.testing.assert_allclose(np.abs(np.dot(frames[1][j][1], turn)), 1.0, atol=1e-6)  # the same rotation
    differ = np.abs(images[0] - images[1]).sum(axis=2) > 30
    assert differ.mean() < 0.001, f"{differ.mean():.2%} of the pixels differ"


def test_only_the_first_pedestrians_asked_for_are_physical_through_the_cli(tmp_path: Path) -> None:
    proc = _amble(tmp_path, "run", "--scene", "sidewalk", "--agents", 4, "--physical", 2, "--seconds", 1)
    assert "physical: agents 0-1, the other 2 posed kinematically" in proc.stdout
    with pytest.raises(AmbleError, match="physical: expected how many"):
        SimBackend(physical=-1)


# -- scenes and rendering -------------------------------------------------------------------------
def test_a_scene_places_the_agents_and_names_the_look_around_targets() -> None:
    scene = load_scene("sidewalk")
    start_m, heading = scene.placement(8)
    assert {"kiosk", "bench", "sign"} <= set(scene.objects_m)
    assert np.any(np.cos(heading) > 0) and np.any(np.cos(heading) < 0)  # both directions
    rt = build("neutral", 8, seed=1, scene="sidewalk", backend=None)
    assert rt.behaviour.sampler.environment == tuple(scene.objects_m)
    assert rt.animation.objects.keys() == scene.objects_m.keys()
    slots = len(scene.slots_m)  # the first people stand on the start slots, the crowd places the rest
    np.testing.assert_allclose(rt.animation.root()[0][:slots, :2], start_m[:slots, :2])


@pytest.mark.parametrize("name", ["plain", "sidewalk"])
def test_the_scenery_is_every_tile_on_few_bodies(name: str) -> None:
    """Each body costs the physics step time, so a box's tiles share bodies; none of them is dropped."""
    scene = load_scene(name)
    client = pb.connect(pb.DIRECT)
    try:
        bodies = scene_build(client, scene)
        boxes = (scene.ground, *scene.boxes)
        tiles = sum(int(np.prod(np.maximum(np.ceil(b.size_m[:2] / _TILE_M), 1))) for b in boxes)
        shapes = [pb.getVisualShapeData(b, physicsClientId=client) for b in bodies]
        assert sum(len(s) for s in shapes) == tiles
        assert len(bodies) <= len(boxes) + tiles // 16
        colors = {tuple(np.round(row[7], 3)) for s in shapes for row in s}
        assert colors == {tuple(np.round(b.color, 3)) for b in boxes}
    finally:
        pb.disconnect(client)


def test_a_rendered_frame_shows_the_puppet() -> None:
    backend = SimBackend(scene="plain")
    backend.open(DOFS, 1, 1 / 30)
    try:
        renderer = Renderer(backend, (320, 240))
        with_puppet = renderer.frame().astype(int)
        for body in backend.bodies:  # the same view with the puppet far away: the background
            pb.resetBasePositionAndOrientation(body, [500.0, 500.0, -50.0], [0, 0, 0, 1],
                                               physicsClientId=backend.client)
        background = renderer.frame().astype(int)
    finally:
        backend.close()
    puppet = np.abs(with_puppet - background).sum(axis=2) > 30
    assert 0.02 < puppet.mean() < 0.4, f"the puppet covers {puppet.mean():.1%} of the image"
    rows, cols = np.nonzero(puppet)
    assert rows.max() - rows.min() > 0.4 * 240  # standing tall in the frame
    assert rows.max() - rows.min() > 2 * (cols.max() - cols.min())  # taller than wide: a person


def _amble(tmp_path: Path, *args: object) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "runtime.cli", *map(str, args)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return proc


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_a_short_run_through_the_cli_writes_a_video_matching_the_trace(tmp_path: Path, suffix: str) -> None:
    import imageio.v2 as imageio

    seconds, fps = 2, load_scene("sidewalk").camera.fps
    out = _amble(tmp_path, "run", "--scene", "sidewalk", "--agents", 2, "--agent", "sad,happy", "--seconds", seconds,
                 "--seed", 3, "--render", f"v{suffix}", "--render-size", "160x120", "--trace", "t.jsonl").stdout
    frames = int(round(seconds * fps))
    assert f"video: v{suffix} ({frames} frames at {fps:g} fps, 160x120)" in out
    assert "stance-foot slip" in out
    reader = imageio.get_reader(tmp_path / f"v{suffix}")
    count = reader.count_frames() if suffix == ".mp4" else reader.get_length()
    assert count == frames
    assert reader.get_data(0).shape[:2] == (120, 160)
    lines = [json.loads(line) for line in (tmp_path / "t.jsonl").read_text().splitlines()]
    header, events, summary = lines[0], lines[1:-1], lines[-1]
    assert header["backend"] == "sim"
    span_s = frames / fps  # the last frame shows this simulated time, and the trace ends there
    assert summary["t"] == pytest.approx(span_s)
    assert all(0 <= e["t"] <= span_s + 1e-9 for e in events)


@pytest.mark.parametrize("body, n_measured", [(None, 46), ("puppet", 88)])
def test_the_cli_runs_the_reduced_body_or_the_full_one(tmp_path: Path, body: str | None, n_measured: int) -> None:
    args = ("--body", body) if body else ()
    proc = _amble(tmp_path, "run", "--backend", "sim", *args, "--seconds", 1, "--joints", "j.npz")
    assert f"{n_measured} joints from the canonical skeleton's 88" in proc.stderr
    samples = np.load(tmp_path / "j.npz")
    assert samples["targets_rad"].shape[2] == 88  # the runtime drives the canonical skeleton either way
    assert samples["measured_rad"].shape[2] == len(samples["measured_names"]) == n_measured


def test_render_mistakes_are_one_line_errors(tmp_path: Path) -> None:
    for args, message in ((("--render", "v.avi"), "must end in .mp4 or .gif"),
                          (("--render", "v.mp4", "--render-size", "161x120"), "even width and height"),
                          (("--render", "v.mp4", "--render-size", "big"), "WIDTHxHEIGHT"),
                          (("--scene", "moon"), "configs/scenes"),
                          (("--backend", "record", "--render", "v.mp4"), "apply to --backend sim only"),
                          (("--backend", "dynamixel", "--scene", "sidewalk"), "a servo rig walks no world"),
                          (("--body", "puppet"), "apply to --backend sim only"),
                          (("--physical", "2"), "apply to --backend sim only"),
                          (("--backend", "sim", "--physical", "-1"), "0 or more"),
                          (("--backend", "sim", "--body", "moon"), "configs/bodies"),
                          (("--backend", "sim", "--rate", "100"), "whole multiple of the physics step")):
        proc = subprocess.run([sys.executable, "-m", "runtime.cli", "run", "--seconds", "1", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, (args, proc.stderr)
        assert message in proc.stderr and "Traceback" not in proc.stderr, (args, proc.stderr)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 640), st.floats(0, 480), st.integers(10, 120), st.integers(8, 20)),
                max_size=40))
def test_placed_labels_never_overlap(labels: list) -> None:
    anchors = [(u, v) for u, v, _, _ in labels]
    sizes = [(-w / 2, -h, w / 2, 0) for _, _, w, h in labels]
    boxes = [b for b in place_labels(anchors, sizes) if b is not None]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    if labels:
        assert place_labels(anchors[:1], sizes[:1])[0] is not None  # a lone label is always shown


def test_the_labels_of_pedestrians_side_by_side_do_not_overlap_on_a_rendered_frame() -> None:
    backend = SimBackend(scene="plain")
    backend.open(DOFS, 3, 1 / 30)
    try:
        backend.set_root(np.array([[0.0, 0.0, 0.95], [0.25, 0.0, 0.95], [0.5, 0.3, 0.95]]), np.zeros(3))
        backend.advance(1 / 30)
        renderer = Renderer(backend, (640, 480), ["happy", "sad", "speaker"])
        renderer.frame()
    finally:
        backend.close()
    shown = [b for b in renderer.placed if b is not None]
    assert len(shown) >= 2  # moved apart rather than dropped where there is room
    for i, a in enumerate(shown):
        for b in shown[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)


def test_the_sidewalk_camera_keeps_the_pedestrians_it_follows_readable() -> None:
    # At 640x480, every pedestrian the camera follows that is wholly in the shot stands 120 px or taller,
    # measured on rendered frames (pybullet's segmentation mask of each puppet) at 5, 10, 15 and 20 s: the
    # demo's shot, which keeps the speaker (agent 5) in the middle.
    rt = build("happy,sad,neutral,worried,angry,speaker", 6, seed=1, scene="sidewalk", backend="sim").open()
    heights = []
    try:
        renderer = Renderer(rt.backend, (640, 480), follow=5)
        for _ in range(4):
            for _ in range(150):
                rt.tick()
            renderer.frame(dt_s=10.0)  # the camera settled on where the group is
            view, projection = renderer.camera.matrices()
            *_, seg = pb.getCameraImage(640, 480, view, projection, renderer=pb.ER_TINY_RENDERER,
                                        physicsClientId=rt.backend.client)
            seg = np.reshape(np.asarray(seg), (480, 640))
            body_of = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
            followed = np.cos(rt.backend.headings_rad()) > 0
            for k, body in enumerate(rt.backend.bodies):
                rows, cols = np.nonzero(body_of == body)
                whole = len(rows) and rows.min() > 0 and rows.max() < 479 and cols.min() > 0 and cols.max() < 639
                if followed[k] and whole:
                    heights.append(int(rows.max() - rows.min()))
                assert k != 5 or whole, "the speaker left the shot"
    finally:
        rt.close()
    assert len(heights) >= 8, heights  # most of the followed group stays in the shot
    assert min(heights) >= 120, heights
