"""The patient face: blendshapes, eyes, gaze, vertex correspondence, AU mapping, appearance."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math  # noqa: E402
import warnings  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from twin import face  # noqa: E402

W = H = 320
PATIENT_POS = (1.1, 0.0, 0.0)


def _spec() -> mujoco.MjSpec:
    """The patient placed as a scene would place it, with test lights and a close face camera."""
    spec = mujoco.MjSpec.from_file(str(face.patient_xml_path()))
    spec.body("patient").pos = PATIENT_POS
    wb = spec.worldbody
    wb.add_light(pos=[0.3, -0.4, 2.0], dir=[0.8, 0.4, -0.8], diffuse=[0.6, 0.6, 0.6], castshadow=False)
    wb.add_light(pos=[0.3, 0.5, 1.3], dir=[0.8, -0.5, -0.1], diffuse=[0.3, 0.3, 0.3], castshadow=False)
    # close frontal camera on the eyes and mouth (the robot sits at -x, looking along +x)
    wb.add_camera(name="test_face", pos=[PATIENT_POS[0] - 0.34, 0.0, 1.14], xyaxes=[0, -1, 0, 0, 0, 1],
                  fovy=28)
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    return spec


@pytest.fixture(scope="module")
def gl():
    try:
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        r = mujoco.Renderer(m, 8, 8)
        r.update_scene(mujoco.MjData(m))
        r.render()
        r.close()
    except Exception as exc:  # no GL context on this machine
        pytest.skip(f"no OpenGL context for off-screen rendering ({type(exc).__name__}: {exc})")


class Rig:
    def __init__(self):
        self.model = _spec().compile()
        self.data = mujoco.MjData(self.model)
        self.face = face.PatientFace(self.model)
        self.renderer = mujoco.Renderer(self.model, H, W)
        self.seg = mujoco.Renderer(self.model, H, W)
        self.seg.enable_segmentation_rendering()
        mujoco.mj_forward(self.model, self.data)

    def pose(self, weights=None, **pose):
        self.face.set_weights(weights or {})
        self.face.set_pose(self.data, **pose)
        mujoco.mj_forward(self.model, self.data)

    def rgb(self, weights=None, camera="test_face", **pose) -> np.ndarray:
        self.pose(weights, **pose)
        self.face.upload(self.renderer)
        self.renderer.update_scene(self.data, camera=camera)
        return self.renderer.render().astype(int)

    def geoms(self, weights=None, camera="test_face", **pose) -> np.ndarray:
        """Per-pixel geom id (-1 where no geom)."""
        self.pose(weights, **pose)
        self.face.upload(self.seg)
        self.seg.update_scene(self.data, camera=camera)
        s = self.seg.render()
        return np.where(s[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), s[..., 0], -1)

    def project(self, pts_face, camera="test_face") -> np.ndarray:
        """Pixel (column, row) of points given in the face frame (eye midpoint, -x forward)."""
        m, d = self.model, self.data
        site = d.site("patient_eye_mid")
        world = site.xpos + np.asarray(pts_face) @ site.xmat.reshape(3, 3).T
        cam = d.camera(camera)
        rel = (world - cam.xpos) @ cam.xmat.reshape(3, 3)  # camera frame: x right, y up, -z ahead
        f = 0.5 * H / math.tan(math.radians(m.cam_fovy[m.camera(camera).id]) / 2)
        return np.stack([W / 2 + f * rel[:, 0] / -rel[:, 2], H / 2 - f * rel[:, 1] / -rel[:, 2]], -1)

    def box(self, y, z, x=-0.03, camera="test_face"):
        """Pixel box (r0, r1, c0, c1) covering face-frame y range and z range at depth x."""
        corners = np.array([[x, yy, zz] for yy in y for zz in z])
        px = self.project(corners, camera)
        c0, c1 = np.clip([px[:, 0].min(), px[:, 0].max()], 0, W).astype(int)
        r0, r1 = np.clip([px[:, 1].min(), px[:, 1].max()], 0, H).astype(int)
        return r0, r1 + 1, c0, c1 + 1

    def close(self):
        self.renderer.close()
        self.seg.close()


@pytest.fixture(scope="module")
def rig(gl):
    r = Rig()
    yield r
    r.close()


def _changed(a, b, threshold=12):
    return np.abs(a - b).sum(-1) > threshold


def _count(mask, box):
    r0, r1, c0, c1 = box
    return int(mask[r0:r1, c0:c1].sum())


# --- model --------------------------------------------------------------------------------------

def test_model_layout_and_stepping():
    model = _spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # eye midpoint at seated eye height, in front of the robot
    np.testing.assert_allclose(data.site("patient_eye_mid").xpos, [1.1, 0.0, 1.17], atol=1e-9)
    mid = 0.5 * (data.body("patient_eye_left").xpos + data.body("patient_eye_right").xpos)
    np.testing.assert_allclose(mid, [1.1, 0.0, 1.17], atol=1e-9)
    assert data.body("patient_eye_left").xpos[1] < 0 < data.body("patient_eye_right").xpos[1]  # faces -x
    for name in ("patient_torso_pitch", "patient_neck_yaw", "patient_neck_pitch", "patient_neck_roll",
                 "patient_eye_left_yaw", "patient_eye_left_pitch", "patient_eye_right_yaw",
                 "patient_eye_right_pitch"):
        jid = model.joint(name).id
        assert model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.dof_damping[model.jnt_dofadr[jid]] > 0
    root = model.body("patient").id
    for b in range(model.nbody):
        if b != root and model.body_rootid[b] == root:
            assert model.body_gravcomp[b] == 1, model.body(b).name
    g = model.geom("patient_face")
    assert (g.contype[0], g.conaffinity[0], g.group[0]) == (0, 0, 2)
    assert model.mesh(g.dataid[0]).name == "patient_face"
    for name in ("patient_hair", "patient_eye_left_iris", "patient_eye_right_iris",
                 "patient_eye_left_pupil", "patient_eye_left_sclera"):
        model.geom(name)
    assert model.nlight == 2  # only the test lights: the patient brings none
    face.PatientFace(model).set_pose(data, head_yaw=0.3, head_pitch=-0.1, gaze_yaw=0.2, posture=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(200):
            mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))


def test_set_pose_writes_and_clamps():
    model = _spec().compile()
    data = mujoco.MjData(model)
    pf = face.PatientFace(model)
    pf.set_pose(data, head_yaw=5.0, head_pitch=0.2, gaze_yaw=-9.0, gaze_pitch=0.1, posture=0.3)
    q = lambda n: data.qpos[model.jnt_qposadr[model.joint(n).id]]  # noqa: E731
    assert q("patient_neck_yaw") == pytest.approx(model.joint("patient_neck_yaw").range[1])
    assert q("patient_neck_pitch") == pytest.approx(0.2)
    assert q("patient_eye_left_yaw") == q("patient_eye_right_yaw") == pytest.approx(
        model.joint("patient_eye_left_yaw").range[0])
    assert q("patient_eye_right_pitch") == pytest.approx(0.1)
    assert q("patient_torso_pitch") == pytest.approx(0.3)
    # positive head pitch looks up, positive yaw turns to the patient's left (-y)
    pf.set_pose(data, head_pitch=0.3, head_yaw=0.3)
    mujoco.mj_forward(model, data)
    fwd = -data.site("patient_eye_mid").xmat.reshape(3, 3)[:, 0]
    assert fwd[2] > 0.2 and fwd[1] < -0.2
    with pytest.raises(ValueError):
        pf.set_pose(data, head_yaw=float("nan"))


def test_attached_under_prefix():
    parent = mujoco.MjSpec()
    parent.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    child = mujoco.MjSpec.from_file(str(face.patient_xml_path()))
    frame = parent.worldbody.add_frame(pos=[1.1, 0, 0])
    frame.attach_body(child.body("patient"), "pt_", "")
    model = parent.compile()
    pf = face.PatientFace(model, prefix="pt_")
    pf.set_weights({"jawOpen": 1.0})
    face.apply_appearance(model, face.APPEARANCES["dark_bald"], prefix="pt_")
    assert model.geom("pt_patient_hair").rgba[3] == 0
    with pytest.raises(ValueError):
        face.PatientFace(model)  # no unprefixed mesh


# --- vertex correspondence -------------------------------------------------------------------

def test_zero_weights_restore_compiled_vertices_exactly():
    model = _spec().compile()
    fresh = _spec().compile()
    i = model.mesh("patient_face").id
    sl = slice(model.mesh_vertadr[i], model.mesh_vertadr[i] + model.mesh_vertnum[i])
    pf = face.PatientFace(model)
    assert np.array_equal(model.mesh_vert[sl], fresh.mesh_vert[sl])
    pf.set_weights({"jawOpen": 1.0, "mouthSmileLeft": 0.7, "eyeBlinkRight": 1.0})
    moved = np.abs(model.mesh_vert[sl] - fresh.mesh_vert[sl]).max()
    assert moved > 0.005  # the jaw moves by centimetres
    pf.set_weights({name: 0.0 for name in face.BLENDSHAPES})
    assert np.array_equal(model.mesh_vert[sl], fresh.mesh_vert[sl])
    # the map really is the file's order: file V0 through the compiler's transform
    with np.load(face.blendshape_path()) as z:
        v0 = z["V0"]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.mesh_quat[i])
    back = fresh.mesh_vert[sl] @ rot.reshape(3, 3).T + model.mesh_pos[i]
    assert np.abs(back - v0[pf.index]).max() < 1e-5


def test_jaw_delta_lands_on_the_jaw_vertices():
    """Deltas follow the correspondence: jawOpen moves the chin down, not the forehead."""
    model = _spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pf = face.PatientFace(model)
    g = model.geom("patient_face").id

    def world_verts():
        v = pf.current_vertices()
        return data.geom_xpos[g] + v @ data.geom_xmat[g].reshape(3, 3).T

    rest = world_verts()
    pf.set_weights({"jawOpen": 1.0})
    dz = world_verts()[:, 2] - rest[:, 2]
    eye_z = data.site("patient_eye_mid").xpos[2]
    chin = (rest[:, 2] < eye_z - 0.10) & (rest[:, 0] < 1.1 - 0.02)
    brow = rest[:, 2] > eye_z + 0.01
    assert dz[chin].mean() < -0.01
    assert np.abs(dz[brow]).max() == 0.0


def _corrupt(tmp_path, how):
    with np.load(face.blendshape_path()) as z:
        arrays = {k: z[k] for k in z.files}
    rng = np.random.default_rng(0)
    if how == "permute_v0":
        arrays["V0"] = arrays["V0"][rng.permutation(len(arrays["V0"]))]
    elif how == "permute_all":  # V0 and deltas reordered together, triangles left alone
        p = rng.permutation(len(arrays["V0"]))
        arrays["V0"], arrays["deltas"] = arrays["V0"][p], arrays["deltas"][:, p]
    elif how == "move_vertex":
        arrays["V0"] = arrays["V0"].copy()
        arrays["V0"][123] += 0.001
    elif how == "drop_vertex":
        arrays["V0"], arrays["deltas"] = arrays["V0"][:-1], arrays["deltas"][:, :-1]
    path = tmp_path / f"{how}.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("how", ["permute_v0", "permute_all", "move_vertex", "drop_vertex"])
def test_corrupted_blendshape_file_is_rejected(tmp_path, how):
    model = _spec().compile()
    with pytest.raises(face.FaceCorrespondenceError):
        face.PatientFace(model, blendshapes=_corrupt(tmp_path, how))


def test_blendshape_file_lists_the_names_and_local_shapes():
    with np.load(face.blendshape_path()) as z:
        assert tuple(str(n) for n in z["names"]) == face.BLENDSHAPES
        v0, deltas = z["V0"], z["deltas"]
    assert 3000 <= len(v0) <= 12000
    k = {n: i for i, n in enumerate(face.BLENDSHAPES)}
    moved = lambda n: np.linalg.norm(deltas[k[n]], axis=1) > 0  # noqa: E731
    z = v0[:, 2]
    for n in face.BLENDSHAPES:
        assert moved(n).any(), n
    assert not (moved("mouthSmileLeft") & (z > 0.0)).any()      # no brow motion in a smile
    assert not (moved("browInnerUp") & (z < -0.02)).any()        # no mouth motion in a brow raise
    assert not (moved("eyeBlinkLeft") & (v0[:, 1] > 0)).any()    # the left eye is at y < 0
    assert not (moved("mouthSmileLeft") & (v0[:, 1] > 0.005)).any()
    assert not (moved("jawOpen") & (z > -0.03)).any()


# --- rendering --------------------------------------------------------------------------------

def test_smile_changes_only_the_mouth_region(rig):
    neutral = rig.rgb()
    smile = rig.rgb({"mouthSmileLeft": 1.0, "mouthSmileRight": 1.0})
    changed = _changed(neutral, smile)
    mouth = rig.box(y=(-0.045, 0.045), z=(-0.095, -0.045))
    brow = rig.box(y=(-0.055, 0.055), z=(0.008, 0.040))
    assert _count(changed, mouth) > 300
    assert _count(changed, brow) == 0
    # changes stay within the lower face
    rows = np.nonzero(changed.any(1))[0]
    assert rows.min() >= rig.box(y=(0, 0), z=(-0.01, -0.01))[0]


def test_brow_raise_changes_only_the_brow_region(rig):
    neutral = rig.rgb()
    brow_up = rig.rgb({"browInnerUp": 1.0})
    changed = _changed(neutral, brow_up)
    brow = rig.box(y=(-0.045, 0.045), z=(0.004, 0.045))
    mouth_chin = rig.box(y=(-0.05, 0.05), z=(-0.13, -0.035))
    assert _count(changed, brow) > 150
    assert _count(changed, mouth_chin) == 0


def _eye_geoms(model, side):
    return [model.geom(f"patient_eye_{side}_{p}").id for p in ("sclera", "iris", "pupil")]


def test_blink_closes_the_left_eye(rig):
    m = rig.model
    left_box = rig.box(y=(-0.050, -0.013), z=(-0.012, 0.012))
    right_box = rig.box(y=(0.013, 0.050), z=(-0.012, 0.012))
    assert right_box[3] <= left_box[2]  # the patient's left eye (y < 0) appears on the image right
    open_ = rig.geoms()
    shut = rig.geoms({"eyeBlinkLeft": 1.0})

    def eye_pixels(seg, side, box):
        r0, r1, c0, c1 = box
        return int(np.isin(seg[r0:r1, c0:c1], _eye_geoms(m, side)).sum())

    iris_open = int(np.isin(open_, [m.geom("patient_eye_left_iris").id]).sum())
    assert iris_open > 150  # open eyes show the iris at rest
    assert eye_pixels(open_, "left", left_box) > 400 and eye_pixels(open_, "right", right_box) > 400
    assert eye_pixels(shut, "left", left_box) < 0.1 * eye_pixels(open_, "left", left_box)
    assert eye_pixels(shut, "right", right_box) > 0.9 * eye_pixels(open_, "right", right_box)


def test_left_eye_is_on_the_image_right(rig):
    seg = rig.geoms()
    cols = np.nonzero(np.isin(seg, _eye_geoms(rig.model, "left")))[1]
    assert cols.mean() > W / 2


def test_gaze_moves_the_iris(rig):
    iris = [rig.model.geom("patient_eye_right_iris").id, rig.model.geom("patient_eye_right_pupil").id]

    def centroid(**pose):
        seg = rig.geoms(**pose)
        r, c = np.nonzero(np.isin(seg, iris))
        assert len(c) > 50
        return c.mean(), r.mean()

    c0, r0 = centroid()
    c_left, _ = centroid(gaze_yaw=0.35)    # patient's left = camera's right
    c_right, _ = centroid(gaze_yaw=-0.35)
    _, r_up = centroid(gaze_pitch=0.3)
    assert c_left - c0 > 4.0
    assert c0 - c_right > 4.0
    assert r0 - r_up > 1.5  # looking up moves the (visible) iris up the image, under the upper lid


def test_jaw_open_shows_the_mouth_cavity(rig):
    m = rig.model
    dark = [m.geom("patient_mouth_cavity").id, m.geom("patient_teeth_upper").id]
    closed = int(np.isin(rig.geoms(), dark).sum())
    opened = int(np.isin(rig.geoms({"jawOpen": 1.0}), dark).sum())
    assert opened > closed + 400


def test_appearance_presets_recolour_the_face(rig):
    m = rig.model
    cheek = rig.box(y=(-0.050, -0.035), z=(-0.040, -0.025))
    try:
        face.apply_appearance(m, face.APPEARANCES["fair_blond"])
        fair = rig.rgb()
        face.apply_appearance(m, face.APPEARANCES["deep_black"])
        deep = rig.rgb()
    finally:
        face.apply_appearance(m, face.APPEARANCES["light_brown"])
    r0, r1, c0, c1 = cheek
    mean_fair = fair[r0:r1, c0:c1].reshape(-1, 3).mean(0)
    mean_deep = deep[r0:r1, c0:c1].reshape(-1, 3).mean(0)
    assert (mean_fair - mean_deep).min() > 40
    assert len({a.skin_rgb for a in face.APPEARANCES.values()}) >= 4


def test_hair_can_be_hidden(rig):
    m = rig.model
    blue = face.Appearance(skin_rgb=(0.8, 0.65, 0.55), hair=True, hair_rgb=(0.05, 0.15, 0.95))
    try:
        face.apply_appearance(m, blue)
        with_hair = rig.rgb(camera="patient_front")
        seg = rig.geoms(camera="patient_front")
        face.apply_appearance(m, face.Appearance(blue.skin_rgb, False, blue.hair_rgb))
        bald = rig.rgb(camera="patient_front")
    finally:
        face.apply_appearance(m, face.APPEARANCES["light_brown"])
    bluish = lambda img: (img[..., 2] > img[..., 0] + 40) & (img[..., 2] > 60)  # noqa: E731
    hair_px = np.isin(seg, [m.geom("patient_hair").id])
    assert hair_px.sum() > 1000
    assert bluish(with_hair)[hair_px].mean() > 0.8
    assert bluish(bald).sum() < 20


def test_apply_appearance_validates():
    model = _spec().compile()
    with pytest.raises(ValueError):
        face.apply_appearance(model, face.Appearance(skin_rgb=(1.2, 0.5, 0.5)))
    with pytest.raises(ValueError):
        face.apply_appearance(model, face.APPEARANCES["fair_blond"], prefix="nobody/")


# --- weights ----------------------------------------------------------------------------------

def test_weights_from_aus():
    w = face.weights_from_aus({"AU12": 5.0})
    assert w["mouthSmileLeft"] == pytest.approx(1.0) and w["mouthSmileRight"] == pytest.approx(1.0)
    assert w["eyeBlinkLeft"] == 0.0 and w["browInnerUp"] == 0.0
    assert set(w) == set(face.BLENDSHAPES) and all(0.0 <= v <= 1.0 for v in w.values())
    w = face.weights_from_aus({"AU45_r": 4.5, "AU01": 2.5})
    assert w["eyeBlinkLeft"] > 0.85 and w["eyeBlinkRight"] > 0.85
    assert w["browInnerUp"] == pytest.approx(0.5)
    assert face.weights_from_aus({"AU26": 9.0})["jawOpen"] == 1.0  # clipped to the 0..5 scale
    for bad in ({"AU03": 1.0}, {"AU99": 1.0}, {"smile": 1.0}):
        with pytest.raises(ValueError):
            face.weights_from_aus(bad)
    with pytest.raises(ValueError):
        face.weights_from_aus({"AU12": float("nan")})
    for au, shapes in face.AU_TO_BLENDSHAPES.items():
        assert set(shapes) <= set(face.BLENDSHAPES), au


def test_set_weights_rejects_bad_input():
    model = _spec().compile()
    pf = face.PatientFace(model)
    for bad in ({"notAShape": 0.5}, {"jawOpen": float("nan")}, {"jawOpen": 1.5}, {"jawOpen": -0.1},
                {"jawOpen": float("inf")}):
        with pytest.raises(ValueError):
            pf.set_weights(bad)
    pf.set_weights({"jawOpen": 1.0})
    assert pf.weights["jawOpen"] == 1.0 and pf.weights["mouthSmileLeft"] == 0.0


def test_unknown_mesh_raises():
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    with pytest.raises(ValueError):
        face.PatientFace(model)


# --- face shapes ----------------------------------------------------------------------------

def test_face_shapes_reshape_the_lower_face_and_keep_the_eyes_hair_and_neck():
    model = _spec().compile()
    pf = face.PatientFace(model)
    v_file = pf._v0_file
    oval = pf.current_vertices()
    shapes = {}
    for name in face.FACE_SHAPES[1:]:
        pf.set_shape(name)
        shapes[name] = pf.current_vertices()
        moved = np.linalg.norm(shapes[name] - oval, axis=1)
        assert moved.max() > 0.004, name  # millimetres of difference: another face
        eye_band = np.abs(v_file[:, 2]) < 0.012
        crown = v_file[:, 2] > 0.03
        neck = v_file[:, 2] < -0.18
        assert moved[eye_band | crown | neck].max() < 1e-9, name
    # broad is wider across the cheeks than narrow_older
    cheeks = (v_file[:, 2] > -0.07) & (v_file[:, 2] < -0.03) & (v_file[:, 0] < 0.02)  # the face, not the ears

    def width(v):
        return np.ptp(v[cheeks] @ pf._to_compiled(np.array([[0.0, 1.0, 0.0]]))[0])

    assert width(shapes["broad"]) > width(oval) > width(shapes["narrow_older"])
    # the blendshapes act on the new face; back to oval restores the rest face exactly
    pf.set_weights({"jawOpen": 1.0})
    pf.set_shape("oval")
    pf.set_weights({})
    assert np.array_equal(pf.current_vertices(), oval)
    with pytest.raises(ValueError, match="unknown face shape 'round'"):
        pf.set_shape("round")


def test_every_appearance_names_a_shape_and_the_never_fitted_ones_a_shape_of_their_own():
    from twin.perception import HELDOUT_APPEARANCES, TRAIN_APPEARANCES

    assert all(a.shape in face.FACE_SHAPES for a in face.APPEARANCES.values())
    fitted = {face.APPEARANCES[a].shape for a in TRAIN_APPEARANCES}
    assert len(fitted) >= 2 and not fitted & {face.APPEARANCES[a].shape for a in HELDOUT_APPEARANCES}
    model = _spec().compile()
    with pytest.raises(ValueError, match="unknown face shape"):
        face.apply_appearance(model, face.Appearance((0.5, 0.4, 0.3), shape="round"))
