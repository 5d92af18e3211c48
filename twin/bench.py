"""Speed of the full twin loop against raw MuJoCo physics of the same model, side by side."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout

from twin.behaviours import load_script
from twin.runtime import Twin


def bench_twin(seconds: float = 20.0, script: str = "listening", repeats: int = 3,
               presets: tuple[str, ...] = ("accurate", "fast")) -> dict[str, dict[str, float | str]]:
    """Per physics preset (twin.physics): the real-time factor of the full twin loop (behaviours,
    ruckig, servo feed-forward, wear ledger, logging) on ``script``, that of ``mujoco.rollout``
    over the same model, step and number of physics steps, their ratio, and the worst joint
    deviation from a 1 ms run of the same integrator (and from converged physics, RK4 at
    0.25 ms). Loops are timed ``repeats`` times, interleaved, and the best kept."""
    from twin.physics import PRESETS, integrator_name
    from twin.physics_study import run_case

    parsed = load_script(script)
    converged, _ = run_case(parsed.commands, seconds, (0.00025, "RK4"))
    out: dict[str, dict[str, float | str]] = {}
    for preset in presets:
        twin_times, raw_times = [], []
        n_steps = 0
        for _ in range(repeats):
            twin = Twin.create(seed=0, physics=preset)
            for command in load_script(script, frozenset(twin.names)).commands:
                twin.schedule(command)
            t0 = time.perf_counter()
            twin.run(seconds)
            twin_times.append(time.perf_counter() - t0)
            n_steps = twin.tick * twin.substeps

            model = twin.model
            data = mujoco.MjData(model)
            spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
            state = np.zeros((1, mujoco.mj_stateSize(model, spec)))
            mujoco.mj_getState(model, data, state[0], spec)
            control = np.zeros((1, n_steps, model.nu))
            t0 = time.perf_counter()
            rollout.rollout(model, data, state, control)
            raw_times.append(time.perf_counter() - t0)
        q = twin.log()["q"]
        integrator = integrator_name(twin.model)
        one_ms, _ = run_case(parsed.commands, seconds, (0.001, integrator))
        sim_s = n_steps * twin.model.opt.timestep
        full, raw = min(twin_times), min(raw_times)
        dev_1ms = np.abs(q - one_ms["q"]).max(axis=0)
        dev_conv = np.abs(q - converged["q"]).max(axis=0)
        out[preset] = {
            "physics": f"{integrator} at {1e3 * PRESETS[preset][0]:.3g} ms",
            "twin_real_time_factor": sim_s / full,
            "raw_rollout_real_time_factor": sim_s / raw,
            "full_loop_cost_vs_raw_physics": full / raw,
            "deviation_vs_1ms_reference_rad": float(dev_1ms.max()),
            "deviation_vs_converged_rad": float(dev_conv.max()),
            "worst_joint": twin.names[int(dev_conv.argmax())],
            "physics_steps": float(n_steps),
        }
    return out


def bench_render(frames: int = 60, size: tuple[int, int] = (960, 540)) -> dict[str, float]:
    """Composite frames per second of the full video pipeline (robot pose copy, patient
    blendshapes and re-upload, three views, overlays, H.264 encoding) against a bare
    ``mujoco.Renderer`` loop rendering the same three views of the same scene at the same sizes."""
    import tempfile

    from twin import face as face_module
    from twin.render import FrameInfo, compose_frame, view_slots
    from twin.scene import InterviewScene
    from twin.video import VideoWriter

    if frames < 2:
        raise ValueError("--frames must be at least 2")
    cameras = ("wide", "over_patient", "over_robot")
    slots = view_slots(size, len(cameras))
    scene = InterviewScene()
    face = face_module.PatientFace(scene.model)
    scene.before_render.append(face.upload)
    robot_names = [mujoco.mj_id2name(scene.model, mujoco.mjtObj.mjOBJ_JOINT, j)
                   for j in range(scene.model.njnt)
                   if not (mujoco.mj_id2name(scene.model, mujoco.mjtObj.mjOBJ_JOINT, j) or "").startswith("patient")]
    poses = np.random.default_rng(0).uniform(-0.05, 0.05, (frames, len(robot_names)))
    smiles = np.linspace(0.0, 1.0, frames)
    info = FrameInfo(t_s=0.0, item="PHQ-8 2/8: Feeling down, depressed, or hopeless", speaker="patient",
                     subtitle="More than half the days, I think.", timing=(12, 3.5, 0.6, 0.4, 1.0), rapport=0.6,
                     wear={"jaw_pitch": 0.4}, timeline=[(0.0, 1.0, "robot")])

    def pipeline(writer) -> None:
        for k in range(frames):
            scene.set_robot(robot_names, poses[k])
            face.set_weights({"mouthSmileLeft": float(smiles[k]), "mouthSmileRight": float(smiles[k])})
            scene.forward()
            views = {c: scene.render(c, w, h) for c, (_, _, w, h) in zip(cameras, slots)}
            info.t_s = k / 30.0
            writer.write(compose_frame(views, info, size=size))

    renderers = {(w, h): mujoco.Renderer(scene.model, h, w) for _, _, w, h in slots}
    data = mujoco.MjData(scene.model)

    def bare() -> None:
        for _ in range(frames):
            mujoco.mj_kinematics(scene.model, data)
            mujoco.mj_camlight(scene.model, data)
            for camera, (_, _, w, h) in zip(cameras, slots):
                renderer = renderers[(w, h)]
                renderer.update_scene(data, camera=camera)
                renderer.render()

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        bare()
        bare_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        with VideoWriter(f"{tmp}/bench.mp4", fps=30, size=size) as writer:
            pipeline(writer)
        full_s = time.perf_counter() - t0
    for renderer in renderers.values():
        renderer.close()
    scene.close()
    return {"composite_fps": frames / full_s, "bare_fps": frames / bare_s, "ratio": full_s / bare_s}
