"""Model checks in the Menagerie spirit: every scene steps under random controls, warning-free."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.paths import models_dir
from twin.specs import SpecError, load_specs

SCENES = sorted(models_dir().glob("**/scene*.xml")) + sorted(models_dir().glob("scene*.xml"))


def test_scenes_found():
    assert any(p.parent.name == "ameca" for p in SCENES)


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: str(p.relative_to(models_dir())))
def test_scene_steps_one_second_under_random_controls_without_warnings(scene: Path):
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    joint_ids = model.actuator_trnid[:, 0]
    lo, hi = model.jnt_range[joint_ids].T
    steps = round(1.0 / model.opt.timestep)
    for step in range(steps):
        if step % 10 == 0:  # a new random setpoint every 20 ms: harsh, but inside the range
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [
        (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(data.warning) if w.number]
    assert np.all(np.isfinite(data.qpos))


def test_ameca_head_has_ameca_motor_counts():
    model = mujoco.MjModel.from_xml_path(str(models_dir() / "ameca" / "scene.xml"))
    families = [s.family for s in load_specs(model)]
    counts = {f: families.count(f) for f in set(families)}
    # Engineered Arts: 5 neck motors; 27 face motors = 4 eyeball, 4 eyelid, 4 eyebrow, 2 jaw, 12 lip, 1 nose.
    assert counts == {"neck": 5, "eye": 4, "lid": 4, "brow": 4, "jaw": 2, "lip": 12, "nose": 1}
    assert model.nu == 32
    for i in range(model.nu):
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i, 0])
        assert model.actuator(i).name == f"{joint}_act"
    # Visual geoms never collide.
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    # The head carries a realistic mass (a few kg) on the neck chain.
    head = model.body("head").id
    subtree = model.body_subtreemass[head]
    assert 2.0 < subtree < 5.0
    for name in ("eye_left", "eye_right"):
        model.camera(name)
        model.site(f"{name}_gaze")


def test_specs_reject_bad_side_files(tmp_path):
    model = mujoco.MjModel.from_xml_path(str(models_dir() / "ameca" / "scene.xml"))
    bad = tmp_path / "actuators.json"
    bad.write_text("{ not json")
    with pytest.raises(SpecError, match="not valid JSON"):
        load_specs(model, bad)
    good = (models_dir() / "ameca" / "actuators.json").read_text()
    bad.write_text(good.replace('"max_jerk": 100.0', '"max_jerk": -1'))
    with pytest.raises(SpecError, match="neck_lower_pitch.max_jerk: must be finite and > 0"):
        load_specs(model, bad)
    bad.write_text(good.replace('"nose_wrinkle": {"family": "nose"}', '"nose_wrinkle": {"family": "ear"}'))
    with pytest.raises(SpecError, match="unknown family 'ear'"):
        load_specs(model, bad)
