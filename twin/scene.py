"""The interview room: the Ameca head and a seated patient, composed with ``mujoco.MjSpec``.

The physics twin (``twin.runtime.Twin``) simulates the robot-only model; rendering uses the
room built here, whose robot keeps the robot model's joint, actuator, camera and site names, so
the twin's joint angles are copied into it by name each frame (``InterviewScene.set_robot``).

Layout (world frame, metres): the robot's ``base`` at the origin (eyes near (0.1, 0, 1.25)),
facing +x; the patient attached at (1.1, 0, 0), facing -x (eye midpoint near (1.1, 0, 1.17)),
sitting on a chair; a back wall at y=+1.7, walls behind the robot (x=-1.4) and behind the
patient (x=2.7); key / fill / rim lights.

Cameras added here:
  ``wide``          side-on two-shot: the robot on the left, the patient on the right, in profile.
  ``over_patient``  over the patient's right shoulder onto the robot's face.
  ``over_robot``    over the robot's left shoulder onto the patient's face.
plus the robot's own ``eye_left`` / ``eye_right`` / ``head_forward`` cameras.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from twin.atomic import atomic_write_text
from twin.paths import models_dir

ROOM_CAMERAS = ("wide", "over_patient", "over_robot")
VIEW_CAMERAS = ("wide", "over_patient", "over_robot", "eye_left")
PATIENT_OFFSET = (1.1, 0.0, 0.0)

ROBOT_EYES = np.array([0.1, 0.0, 1.25])
PATIENT_EYES = np.array([1.1, 0.0, 1.17])


def default_patient_xml() -> Path:
    return models_dir() / "patient" / "patient.xml"


def default_robot_xml() -> Path:
    return models_dir() / "ameca" / "ameca_head.xml"


_EMPTY_PREFIX = "Attaching a spec with an empty prefix"


@contextlib.contextmanager
def _quiet_empty_prefix() -> Iterator[None]:
    """Silence MuJoCo's advisory about attaching with an empty prefix (the robot and patient
    are attached with their own names on purpose; their names do not clash, and the saved
    MJCF is checked to load). Every other MuJoCo warning is passed on."""
    previous = mujoco.get_mju_user_warning()

    def handler(message: str) -> None:
        if _EMPTY_PREFIX in message:
            return
        if previous is not None:
            previous(message)
        else:
            warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_EMPTY_PREFIX)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _look_at(pos: Sequence[float], target: Sequence[float]) -> list[float]:
    """``xyaxes`` for a camera at ``pos`` looking at ``target`` with world z up."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.round(5), *up.round(5)]


def _resolve_files(child: mujoco.MjSpec, base: Path) -> None:
    """Make the child's asset file paths absolute, so they survive attachment elsewhere."""
    for kind, sub in ((child.meshes, child.meshdir), (child.textures, child.texturedir),
                      (child.hfields, "")):
        for asset in kind:
            if asset.file and not os.path.isabs(asset.file):
                asset.file = str((base / (sub or "") / asset.file).resolve())
    child.meshdir = ""
    child.texturedir = ""


def _rename_clashing_assets(child: mujoco.MjSpec, taken: set[str], prefix: str) -> None:
    """Rename the child's materials / textures / meshes whose names are already used by the
    parent (e.g. both models call their material ``skin``), updating the references."""
    renames: dict[str, dict[str, str]] = {"material": {}, "texture": {}, "mesh": {}}
    for kind, items in (("material", child.materials), ("texture", child.textures),
                        ("mesh", child.meshes)):
        for item in items:
            if item.name and item.name in taken:
                renames[kind][item.name] = item.name = prefix + item.name
    if not any(renames.values()):
        return
    for geom in child.geoms:
        if geom.material in renames["material"]:
            geom.material = renames["material"][geom.material]
        if geom.meshname in renames["mesh"]:
            geom.meshname = renames["mesh"][geom.meshname]
    for site in child.sites:
        if site.material in renames["material"]:
            site.material = renames["material"][site.material]
    for mesh in child.meshes:
        if mesh.material in renames["material"]:
            mesh.material = renames["material"][mesh.material]
    for material in child.materials:
        textures = list(material.textures)
        if any(t in renames["texture"] for t in textures):
            material.textures = [renames["texture"].get(t, t) for t in textures]
    for skin in child.skins:
        if skin.material in renames["material"]:
            skin.material = renames["material"][skin.material]


def _asset_names(spec: mujoco.MjSpec) -> set[str]:
    return {a.name for group in (spec.materials, spec.textures, spec.meshes) for a in group if a.name}


def _room(spec: mujoco.MjSpec) -> None:
    """Floor, walls, rug, chair, robot stand, side table, lights and the room cameras."""
    vis = spec.visual
    vis.global_.offwidth, vis.global_.offheight = 1920, 1080
    vis.global_.azimuth, vis.global_.elevation = 90.0, -12.0
    vis.headlight.ambient = [0.22, 0.21, 0.20]
    vis.headlight.diffuse = [0.10, 0.10, 0.10]
    vis.headlight.specular = [0.0, 0.0, 0.0]
    vis.quality.shadowsize = 1024  # software GL: 2048 costs ~35% more per view
    vis.map.znear = 0.01
    spec.stat.center = [0.55, 0.0, 1.0]
    spec.stat.extent = 1.6

    spec.add_texture(name="room_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.55, 0.53, 0.50],
                     rgb2=[0.25, 0.24, 0.23], width=256, height=256)
    spec.add_texture(name="room_floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.42, 0.31, 0.22],
                     rgb2=[0.38, 0.28, 0.20], width=256, height=256)
    floor_mat = spec.add_material(name="room_floor", texrepeat=[6, 6], reflectance=0.05,
                                  specular=0.1)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "room_floor_tex"
    mats = {
        "room_wall": ([0.72, 0.70, 0.64, 1], 0.0), "room_wall_accent": ([0.47, 0.55, 0.52, 1], 0.0),
        "room_rug": ([0.46, 0.30, 0.26, 1], 0.0), "room_wood": ([0.45, 0.31, 0.20, 1], 0.2),
        "room_fabric": ([0.30, 0.33, 0.38, 1], 0.05), "room_metal": ([0.20, 0.21, 0.23, 1], 0.4),
        "room_leaf": ([0.25, 0.45, 0.25, 1], 0.1), "room_pot": ([0.62, 0.44, 0.33, 1], 0.1),
        "room_frame": ([0.12, 0.12, 0.13, 1], 0.2), "room_art": ([0.62, 0.72, 0.80, 1], 0.0),
        "room_cup": ([0.90, 0.90, 0.88, 1], 0.4),
    }
    for name, (rgba, specular) in mats.items():
        spec.add_material(name=name, rgba=rgba, specular=specular, shininess=0.3)

    wb = spec.worldbody
    box, cyl, ell = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_ELLIPSOID

    def geom(name, type_, size, pos, material, **kw):
        return wb.add_geom(name=name, type=type_, size=list(size) + [0] * (3 - len(size)),
                           pos=list(pos), material=material, contype=0, conaffinity=0, **kw)

    geom("floor", mujoco.mjtGeom.mjGEOM_PLANE, [4, 4, 0.05], [0.6, 0, 0], "room_floor")
    geom("back_wall", box, [2.2, 0.03, 1.4], [0.6, 1.73, 1.4], "room_wall")
    geom("front_wall", box, [2.2, 0.03, 1.4], [0.6, -2.9, 1.4], "room_wall")
    geom("robot_wall", box, [0.03, 2.4, 1.4], [-1.43, -0.5, 1.4], "room_wall_accent")
    geom("patient_wall", box, [0.03, 2.4, 1.4], [2.73, -0.5, 1.4], "room_wall")
    geom("ceiling", box, [2.2, 2.4, 0.03], [0.6, -0.5, 2.8], "room_wall")
    geom("rug", box, [0.95, 0.75, 0.004], [0.55, 0, 0.004], "room_rug")
    # Picture on the back wall, between the two.
    geom("picture_frame", box, [0.42, 0.012, 0.28], [0.55, 1.69, 1.62], "room_frame")
    geom("picture", box, [0.38, 0.012, 0.24], [0.55, 1.675, 1.62], "room_art")
    # Robot stand: a column under the torso shell (its bottom is at z ~ 0.71).
    geom("stand_base", cyl, [0.22, 0.02], [-0.03, 0, 0.02], "room_metal")
    geom("stand_column", cyl, [0.06, 0.34], [-0.03, 0, 0.37], "room_metal")
    geom("stand_top", cyl, [0.12, 0.012], [-0.03, 0, 0.70], "room_metal")
    # Patient's armless chair, seat top at z 0.45, back behind the patient (towards +x).
    px = PATIENT_OFFSET[0]
    geom("chair_seat", box, [0.24, 0.24, 0.03], [px + 0.12, 0, 0.42], "room_fabric")
    geom("chair_back", box, [0.03, 0.24, 0.24], [px + 0.38, 0, 0.72], "room_fabric",
         euler=[0, -0.12, 0])
    for i, (dx, dy) in enumerate(((-0.09, -0.2), (-0.09, 0.2), (0.33, -0.2), (0.33, 0.2))):
        geom(f"chair_leg_{i}", cyl, [0.018, 0.195], [px + dx, dy, 0.195], "room_wood")
    # Side table between them, against the back wall side, with a cup; a plant in the corner.
    geom("table_top", cyl, [0.25, 0.015], [0.55, 0.75, 0.55], "room_wood")
    geom("table_column", cyl, [0.03, 0.27], [0.55, 0.75, 0.27], "room_wood")
    geom("table_foot", cyl, [0.16, 0.01], [0.55, 0.75, 0.01], "room_wood")
    geom("cup", cyl, [0.04, 0.05], [0.5, 0.7, 0.615], "room_cup")
    geom("plant_pot", cyl, [0.16, 0.2], [2.3, 1.3, 0.2], "room_pot")
    for i, (dx, dy, dz, r) in enumerate(((0, 0, 0.62, 0.26), (0.12, -0.1, 0.85, 0.2),
                                         (-0.1, 0.08, 0.95, 0.18), (0.02, 0.0, 1.12, 0.14))):
        geom(f"plant_leaves_{i}", ell, [r, r * 0.9, r * 1.2], [2.3 + dx, 1.3 + dy, dz], "room_leaf")

    def light(name, pos, target, diffuse, specular, cutoff, exponent, shadow=False):
        d = np.asarray(target, float) - np.asarray(pos, float)
        wb.add_light(name=name, pos=list(pos), dir=list(d / np.linalg.norm(d)), diffuse=diffuse,
                     specular=[specular] * 3, cutoff=cutoff, exponent=exponent, castshadow=shadow)

    # Soft key from the camera side, high; fill from the back-wall side; one rim per person.
    light("key", [0.55, -1.6, 2.6], [0.55, 0.0, 1.0], [0.62, 0.60, 0.56], 0.18, 50, 1, True)
    light("fill", [0.55, 1.5, 1.7], [0.55, 0.0, 1.1], [0.26, 0.27, 0.30], 0.03, 60, 1)
    light("rim_robot", [-1.1, 0.5, 2.1], [0.0, 0.0, 1.2], [0.34, 0.35, 0.40], 0.25, 35, 2)
    light("rim_patient", [2.3, -0.5, 2.1], [1.15, 0.0, 1.15], [0.34, 0.33, 0.32], 0.2, 35, 2)

    robot_face = [0.08, 0.0, 1.22]
    patient_face = [1.08, 0.0, 1.13]
    cams = {
        "wide": ([0.58, -2.3, 1.2], [0.58, 0.0, 1.02], 29),
        "over_patient": ([1.72, -0.36, 1.38], robot_face, 24),
        "over_robot": ([-0.55, 0.34, 1.42], patient_face, 24),
    }
    for name, (pos, target, fovy) in cams.items():
        cam = wb.add_camera(name=name, pos=pos, fovy=fovy)
        cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        cam.alt.xyaxes = _look_at(pos, target)


def build_spec(patient_xml: Path | None = None, robot_xml: Path | None = None) -> mujoco.MjSpec:
    """The interview room as an (uncompiled) ``MjSpec``; see ``build_scene``."""
    robot_xml = Path(robot_xml) if robot_xml is not None else default_robot_xml()
    spec = mujoco.MjSpec()
    spec.modelname = "interview_room"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    _room(spec)

    robot = mujoco.MjSpec.from_file(str(robot_xml))
    # The room runs the robot's physics options (attach warns on a mismatch, and a warning
    # handler that raises would abort inside MuJoCo).
    spec.option.timestep = robot.option.timestep
    spec.option.integrator = robot.option.integrator
    _resolve_files(robot, robot_xml.resolve().parent)
    _rename_clashing_assets(robot, _asset_names(spec), "robot_")
    with _quiet_empty_prefix():
        spec.attach(robot, frame=spec.worldbody.add_frame(name="robot_mount", pos=[0, 0, 0]),
                    prefix="")

    patient_xml = Path(patient_xml) if patient_xml is not None else default_patient_xml()
    if not patient_xml.exists():
        raise FileNotFoundError(f"patient model not found: {patient_xml}")
    patient = mujoco.MjSpec.from_file(str(patient_xml))
    patient.option.timestep, patient.option.integrator = spec.option.timestep, spec.option.integrator
    _resolve_files(patient, patient_xml.resolve().parent)
    _rename_clashing_assets(patient, _asset_names(spec), "patient_")
    if patient.body("patient") is None:
        raise ValueError("patient model has no body named 'patient'")
    frame = spec.worldbody.add_frame(name="patient_seat", pos=list(PATIENT_OFFSET))
    with _quiet_empty_prefix():
        spec.attach(patient, frame=frame, prefix="")
    return spec


def build_scene(patient_xml: Path | None = None, robot_xml: Path | None = None) -> mujoco.MjModel:
    """Compile the interview room: room + robot (names unchanged) + patient at (1.1, 0, 0).

    ``patient_xml`` defaults to ``models/patient/patient.xml``, ``robot_xml`` to
    ``models/ameca/ameca_head.xml``."""
    spec = build_spec(patient_xml, robot_xml)
    with _quiet_empty_prefix():
        return spec.compile()


def write_scene_xml(path: Path | None = None, patient_xml: Path | None = None) -> Path:
    """Save the composed room as one MJCF (default ``models/scene.xml``) for MuJoCo's viewer.

    Asset files under the models folder are written relative to the output file."""
    path = Path(path) if path is not None else models_dir() / "scene.xml"
    spec = build_spec(patient_xml)
    out_dir = path.resolve().parent
    with _quiet_empty_prefix():
        xml = spec.to_xml()  # compiles with absolute asset paths
    # The saved file names its assets relative to itself (to_xml recompiles, so this is done on
    # the text rather than on the spec).
    for group in (spec.meshes, spec.textures, spec.hfields):
        for asset in group:
            if asset.file and os.path.isabs(asset.file):
                xml = xml.replace(f'file="{asset.file}"', f'file="{os.path.relpath(asset.file, out_dir)}"')
    atomic_write_text(path, xml)
    return path


class InterviewScene:
    """The room's model and data plus one off-screen renderer per view size.

    Per frame: ``set_robot`` (the twin's joint angles), ``set_patient_joints``, ``forward()``,
    then ``render(camera, width, height)`` for each view. Callables in ``before_render`` get the
    renderer once per renderer after each ``forward()`` before its first render (e.g.
    ``PatientFace.upload`` re-uploading a deformed mesh)."""

    def __init__(self, model: mujoco.MjModel | None = None, *, patient_xml: Path | None = None,
                 robot_xml: Path | None = None, shadows: bool = True):
        self.model = model if model is not None else build_scene(patient_xml, robot_xml)
        if not shadows:  # ~2.5x faster views on software (Mesa) GL
            self.model.light_castshadow[:] = 0
        self.data = mujoco.MjData(self.model)
        self.before_render: list[Callable[[mujoco.Renderer], object]] = []
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._hooked: dict[tuple[int, int], int] = {}
        self._generation = 0
        self._robot_maps: dict[tuple[str, ...], np.ndarray] = {}
        m = self.model
        self.patient_joints: dict[str, tuple[int, float, float]] = {}
        for j in range(m.njnt):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or ""
            if name.startswith("patient_"):
                lo, hi = (m.jnt_range[j] if m.jnt_limited[j] else (-np.inf, np.inf))
                self.patient_joints[name] = (int(m.jnt_qposadr[j]), float(lo), float(hi))
        self.cameras = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in range(m.ncam))
        self.forward()

    # state -------------------------------------------------------------------------------
    def robot_qpos_index(self, names: Sequence[str]) -> np.ndarray:
        key = tuple(names)
        idx = self._robot_maps.get(key)
        if idx is None:
            ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in key]
            missing = [n for n, i in zip(key, ids) if i < 0]
            if missing:
                raise KeyError(f"scene has no joints named {missing}")
            idx = self.model.jnt_qposadr[ids].astype(np.intp)
            self._robot_maps[key] = idx
        return idx

    def set_robot(self, names: Sequence[str], angles: np.ndarray) -> None:
        """Copy robot joint angles (radians, in the order of ``names``) into the scene."""
        idx = self.robot_qpos_index(names)
        angles = np.asarray(angles, dtype=float)
        if angles.shape != idx.shape:
            raise ValueError(f"got {angles.shape} angles for {len(idx)} joint names")
        self.data.qpos[idx] = angles

    def set_patient_joints(self, values: dict[str, float]) -> None:
        """Set patient joints by name (radians), clamped to their ranges."""
        for name, value in values.items():
            try:
                adr, lo, hi = self.patient_joints[name]
            except KeyError:
                raise KeyError(f"scene has no patient joint {name!r}") from None
            self.data.qpos[adr] = min(max(float(value), lo), hi)

    def forward(self) -> None:
        """Recompute positions (kinematics only: no dynamics are needed for rendering)."""
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self._generation += 1

    # rendering ---------------------------------------------------------------------------
    def renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (int(width), int(height))
        r = self._renderers.get(key)
        if r is None:
            from twin.render import make_renderer

            r = self._renderers[key] = make_renderer(self.model, *key)
            self._hooked[key] = -1
        return r

    def render(self, camera: str, width: int = 640, height: int = 480,
               out: np.ndarray | None = None) -> np.ndarray:
        """One RGB view (height, width, 3) uint8; pass ``out`` to render into a reused array."""
        if camera not in self.cameras:
            raise KeyError(f"no camera {camera!r}; cameras: {', '.join(self.cameras)}")
        r = self.renderer(width, height)
        key = (int(width), int(height))
        if self._hooked[key] != self._generation:
            for hook in self.before_render:
                hook(r)
            self._hooked[key] = self._generation
        r.update_scene(self.data, camera=camera)
        return r.render(out=out)

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> InterviewScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


if __name__ == "__main__":
    print(write_scene_xml())
