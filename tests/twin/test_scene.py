"""The interview room: composition, names shared with the physics twin, cameras, rendering."""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

import twin  # noqa: F401  (sets MUJOCO_GL)
from twin import scene as sc
from twin.paths import models_dir

ROBOT_XML = models_dir() / "ameca" / "ameca_head.xml"

# A simple seated patient with the real patient model's root body and joint names, facing -x with
# its eye midpoint at local (0, 0, 1.17). It reuses the asset name "skin" (as the robot does) to
# exercise build_scene's asset-name clash handling.
STANDIN_PATIENT_XML = """
<mujoco model="patient_standin">
  <compiler angle="degree"/>
  <asset>
    <material name="skin" rgba="0.80 0.62 0.52 1"/>
    <material name="shirt" rgba="0.28 0.40 0.55 1"/>
    <material name="trousers" rgba="0.20 0.21 0.25 1"/>
    <material name="hair" rgba="0.18 0.12 0.08 1"/>
    <material name="eye" rgba="0.95 0.95 0.95 1"/>
  </asset>
  <worldbody>
    <body name="patient">
      <geom name="patient_thigh_l" type="capsule" size="0.07" fromto="0.22 0.11 0.50 -0.18 0.11 0.52" material="trousers" contype="0" conaffinity="0"/>
      <geom name="patient_thigh_r" type="capsule" size="0.07" fromto="0.22 -0.11 0.50 -0.18 -0.11 0.52" material="trousers" contype="0" conaffinity="0"/>
      <geom name="patient_shin_l" type="capsule" size="0.05" fromto="-0.2 0.11 0.5 -0.24 0.11 0.06" material="trousers" contype="0" conaffinity="0"/>
      <geom name="patient_shin_r" type="capsule" size="0.05" fromto="-0.2 -0.11 0.5 -0.24 -0.11 0.06" material="trousers" contype="0" conaffinity="0"/>
      <body name="patient_torso" pos="0.2 0 0.52">
        <joint name="patient_torso_pitch" type="hinge" axis="0 1 0" range="-20 20" damping="5"/>
        <geom name="patient_chest" type="capsule" size="0.15" fromto="0 0 0.12 -0.04 0 0.34" material="shirt" contype="0" conaffinity="0"/>
        <geom name="patient_shoulders" type="capsule" size="0.06" fromto="-0.04 0.19 0.42 -0.04 -0.19 0.42" material="shirt" contype="0" conaffinity="0"/>
        <geom name="patient_arm_l" type="capsule" size="0.045" fromto="-0.04 0.21 0.42 -0.12 0.2 0.1" material="shirt" contype="0" conaffinity="0"/>
        <geom name="patient_arm_r" type="capsule" size="0.045" fromto="-0.04 -0.21 0.42 -0.12 -0.2 0.1" material="shirt" contype="0" conaffinity="0"/>
        <body name="patient_head" pos="-0.06 0 0.48">
          <joint name="patient_neck_yaw" type="hinge" axis="0 0 1" range="-60 60" damping="1"/>
          <joint name="patient_neck_pitch" type="hinge" axis="0 1 0" range="-30 40" damping="1"/>
          <joint name="patient_neck_roll" type="hinge" axis="1 0 0" range="-25 25" damping="1"/>
          <geom name="patient_neck" type="capsule" size="0.045" fromto="0 0 0 -0.02 0 0.08" material="skin" contype="0" conaffinity="0"/>
          <geom name="patient_face" type="ellipsoid" size="0.095 0.078 0.115" pos="-0.06 0 0.18" material="skin" contype="0" conaffinity="0"/>
          <geom name="patient_hair" type="ellipsoid" size="0.098 0.083 0.07" pos="-0.04 0 0.24" material="hair" contype="0" conaffinity="0"/>
          <body name="patient_eye_left" pos="-0.14 0.032 0.17">
            <joint name="patient_eye_left_yaw" type="hinge" axis="0 0 1" range="-35 35"/>
            <joint name="patient_eye_left_pitch" type="hinge" axis="0 1 0" range="-25 25"/>
            <geom name="patient_eye_left" type="sphere" size="0.012" material="eye" contype="0" conaffinity="0"/>
          </body>
          <body name="patient_eye_right" pos="-0.14 -0.032 0.17">
            <joint name="patient_eye_right_yaw" type="hinge" axis="0 0 1" range="-35 35"/>
            <joint name="patient_eye_right_pitch" type="hinge" axis="0 1 0" range="-25 25"/>
            <geom name="patient_eye_right" type="sphere" size="0.012" material="eye" contype="0" conaffinity="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""



@pytest.fixture(scope="module")
def patient_xml(tmp_path_factory) -> Path:
    """A stand-in patient (same root body and joint names as models/patient/patient.xml)."""
    path = tmp_path_factory.mktemp("patient") / "patient.xml"
    path.write_text(STANDIN_PATIENT_XML)
    return path


@pytest.fixture(scope="module")
def model(patient_xml) -> mujoco.MjModel:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return sc.build_scene(patient_xml)


@pytest.fixture(scope="module")
def room(model, gl):
    with sc.InterviewScene(model) as s:
        yield s


def _names(m: mujoco.MjModel, obj, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, obj, i) for i in range(n)]


def test_builds_and_steps_without_warnings(model, capfd):
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [
        (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(data.warning) if w.number]
    assert np.all(np.isfinite(data.qpos))
    assert "WARNING" not in capfd.readouterr().out


def test_robot_names_match_the_robot_model(model):
    robot = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    obj_type = mujoco.mjtObj
    for obj, n, n_scene in ((obj_type.mjOBJ_ACTUATOR, robot.nu, model.nu), (obj_type.mjOBJ_SITE, robot.nsite, model.nsite)):
        assert _names(model, obj, n_scene) == _names(robot, obj, n)
    robot_joints = _names(robot, obj_type.mjOBJ_JOINT, robot.njnt)
    scene_joints = _names(model, obj_type.mjOBJ_JOINT, model.njnt)
    assert [j for j in scene_joints if not j.startswith("patient_")] == robot_joints
    assert set(_names(robot, obj_type.mjOBJ_CAMERA, robot.ncam)) <= set(_names(model, obj_type.mjOBJ_CAMERA, model.ncam))
    # same joint ranges, so angles copied from the twin stay valid
    for j in robot_joints:
        a, b = robot.joint(j), model.joint(j)
        assert np.allclose(a.range, b.range)
    assert model.nu == robot.nu == 32


def test_cameras_and_patient_joints_exist(model):
    cams = set(_names(model, mujoco.mjtObj.mjOBJ_CAMERA, model.ncam))
    assert {"wide", "over_patient", "over_robot", "eye_left"} <= cams
    joints = set(_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt))
    assert {"patient_torso_pitch", "patient_neck_yaw", "patient_neck_pitch", "patient_neck_roll",
            "patient_eye_left_yaw", "patient_eye_left_pitch", "patient_eye_right_yaw",
            "patient_eye_right_pitch"} <= joints
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "patient_face") >= 0


def test_patient_sits_facing_the_robot(model):
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    patient = data.body("patient")
    assert np.allclose(patient.xpos, sc.PATIENT_OFFSET)
    assert np.allclose(patient.xmat.reshape(3, 3), np.eye(3))
    eyes = (data.body("patient_eye_left").xpos + data.body("patient_eye_right").xpos) / 2
    assert np.allclose(eyes, [1.1, 0.0, 1.17], atol=0.03)
    assert data.body("patient_eye_left").xpos[1] > 0 and eyes[0] > data.body("eye_left").xpos[0] + 0.8


def test_scene_xml_loads():
    path = models_dir() / "scene.xml"
    assert path.exists(), "models/scene.xml missing: run python -m twin.scene"
    m = mujoco.MjModel.from_xml_path(str(path))
    robot = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    assert m.nu == robot.nu
    assert {"wide", "over_patient", "over_robot", "eye_left"} <= set(
        _names(m, mujoco.mjtObj.mjOBJ_CAMERA, m.ncam))
    assert m.body("patient") is not None


def test_write_scene_xml_round_trips(tmp_path, patient_xml):
    out = sc.write_scene_xml(tmp_path / "scene.xml", patient_xml=patient_xml)
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.njnt == sc.build_scene(patient_xml).njnt


def test_set_robot_and_patient_joints(model):
    s = sc.InterviewScene(model)
    robot = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    names = _names(robot, mujoco.mjtObj.mjOBJ_JOINT, robot.njnt)
    angles = np.array([0.01 * (i + 1) for i in range(len(names))])[::-1]
    s.set_robot(names, angles)
    for n, a in zip(names, angles):
        assert s.data.joint(n).qpos[0] == pytest.approx(a)
    with pytest.raises(KeyError):
        s.set_robot(["no_such_joint"], np.zeros(1))
    with pytest.raises(ValueError):
        s.set_robot(names, np.zeros(3))
    s.set_patient_joints({"patient_neck_yaw": 99.0, "patient_neck_pitch": 0.1})
    lo, hi = model.joint("patient_neck_yaw").range
    assert s.data.joint("patient_neck_yaw").qpos[0] == pytest.approx(hi)
    assert s.data.joint("patient_neck_pitch").qpos[0] == pytest.approx(0.1)
    with pytest.raises(KeyError):
        s.set_patient_joints({"neck_yaw": 0.0})
    s.forward()
    assert s.data.body("patient_head").xquat[3] != 0  # yaw applied


# --- rendering ------------------------------------------------------------------------------

def _background(room) -> np.ndarray:
    """The eye_left view of the room with the patient hidden (its geoms made transparent)."""
    m = room.model
    pid = m.body("patient").id
    geoms = [g for g in range(m.ngeom) if _root_is(m, m.geom_bodyid[g], pid)]
    saved = m.geom_rgba[geoms].copy()
    m.geom_rgba[geoms, 3] = 0.0
    try:
        return room.render("eye_left", 320, 240)
    finally:
        m.geom_rgba[geoms] = saved


def _root_is(m, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = m.body_parentid[body]
    return False


def test_every_camera_renders_a_non_blank_frame(room):
    for cam in sc.VIEW_CAMERAS + ("eye_right", "head_forward"):
        img = room.render(cam, 160, 120)
        assert img.shape == (120, 160, 3) and img.dtype == np.uint8
        assert img.std() > 8, cam
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50, cam


def test_patient_is_in_the_robots_eye_view(room):
    room.set_robot(["neck_yaw"], np.zeros(1))
    room.forward()
    with_patient = room.render("eye_left", 320, 240).astype(int)
    without = _background(room).astype(int)
    diff = np.abs(with_patient - without).sum(axis=2) > 30
    centre = diff[80:160, 107:213]  # the central third of the image
    assert centre.mean() > 0.08, f"patient covers only {centre.mean():.0%} of the view centre"
    ys, xs = np.nonzero(diff)
    assert 107 < xs.mean() < 213 and 60 < ys.mean() < 200  # centred on the patient
    assert diff[:20].mean() < 0.05  # and not the whole frame


def test_neck_yaw_changes_the_robot_in_over_patient(room):
    room.set_robot(["neck_yaw"], np.zeros(1))
    room.forward()
    a = room.render("over_patient", 320, 180).astype(int)
    lo, hi = room.model.joint("neck_yaw").range
    room.set_robot(["neck_yaw"], np.array([0.8 * hi]))
    b = room.render("over_patient", 320, 180).astype(int)
    assert np.array_equal(a, b), "render without forward() must not move the robot"
    room.forward()
    b = room.render("over_patient", 320, 180).astype(int)
    changed = np.abs(a - b).sum(axis=2) > 30
    assert changed.sum() > 400
    # and only the robot moved: the patient's (and room's) left part is unchanged near the edges
    assert changed[:, :40].mean() < 0.02
    room.set_robot(["neck_yaw"], np.zeros(1))
    room.forward()


def test_before_render_hooks_run_once_per_forward(room):
    calls = []
    room.before_render.append(lambda r: calls.append(r))
    try:
        room.forward()
        room.render("wide", 160, 120)
        room.render("over_robot", 160, 120)
        assert len(calls) == 1 and isinstance(calls[0], mujoco.Renderer)
        room.render("wide", 200, 100)  # another renderer gets its own upload
        assert len(calls) == 2
        room.forward()
        room.render("wide", 160, 120)
        assert len(calls) == 3
    finally:
        room.before_render.clear()
    with pytest.raises(KeyError):
        room.render("nope", 160, 120)


def test_render_into_reused_buffer(room):
    out = np.empty((120, 160, 3), np.uint8)
    img = room.render("wide", 160, 120, out=out)
    assert img is out and out.std() > 8
    assert np.array_equal(out, room.render("wide", 160, 120))
