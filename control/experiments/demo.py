"""The short end-to-end demo on built-in defaults (``ameca-sim demo``).

A minute of attentive listening on the twin (logs and wear report); a CEM timing policy trained
in seconds; that policy driving one closed-loop interview through the twin, 20 s of it rendered
around its backchannel nods (where a GL context can be made), and the interview's result,
transcript, audit log and wear report.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from dialogue.protocol import describe_event

VIDEO_S = 20.0  # the rendered window of the interview


def describe_window(rendered: dict) -> str:
    """Where the rendered window lies in the interview and the nods in it, in words."""
    from control.closed_loop.video import clock

    nods = ", ".join(f"{clock(n['t_s'])}{' (late: red)' if n['late'] else ''}" for n in rendered["nods"])
    return (f"{clock(rendered['start_s'])}-{clock(rendered['end_s'])} of it, "
            + (f"backchannel nods at {nods}" if nods else "no backchannel nods in the interview"))


def render_demo_video(patient: str, video: str | Path, policy: str, seed: int = 0, *, seconds: float = VIDEO_S,
                      fps: float = 12.0, size: tuple[int, int] = (960, 540), progress=None, notice=print) -> dict:
    """The demo's video: ``seconds`` of the closed-loop interview around its backchannel nods, a
    late one where there is one (``control.closed_loop.video.nod_window``). 20 s at 12 fps is about
    two minutes of software rendering on 2 cores."""
    from control.closed_loop.video import render_interview

    return render_interview(patient, video, fps=fps, seconds=seconds, size=size, seed=seed, around_nods=True,
                            progress=progress, notice=notice, policy=policy)


DEMO_ENTRIES = frozenset({".lock", "twin_listening", "policy", "closed_loop", "interview.mp4"})


def demo_policy_config(seed: int):
    """The run the demo trains into ``OUT/policy``: CEM, 3000 episodes."""
    from control.experiments.train import RunConfig

    return RunConfig(algo="cem", episodes=3000, seed=seed)


def run_demo(out: str | Path = "renders/demo", seconds: float = 60.0, seed: int = 0, patient: str = "S012",
             progress: Callable[[str], Callable | None] = lambda label: None,
             log: Callable[[str], None] = print) -> dict:
    """Run the demo into ``out``; ``progress(label)`` gives a (done, total) callback or None; ``log``
    receives one line per stage. Returns the paths and figures of each stage."""
    from twin.atomic import is_partial_write
    from twin.runfolder import FolderError, claim

    out = Path(out)
    # the demo regenerates its own folder each time (one demo at a time: the lock), and no other
    others = sorted(p.name for p in out.iterdir() if p.name not in DEMO_ENTRIES
                    and not is_partial_write(p.name)) if out.is_dir() else []
    policy = out / "policy"
    if not others and policy.exists():  # a demo's policy is a CEM run of its own; anything else is someone's run
        from control.experiments.studies import StudyError, config_differences

        try:
            changed = config_differences(policy, demo_policy_config(seed))
        except StudyError:
            changed = ["config.json"]
        if changed is None or changed:
            others = ["policy/ (not this demo's CEM run)"]
    if others:
        raise FolderError(f"{out} holds more than a demo ({', '.join(others[:3])}); the demo regenerates its folder, "
                          "so give it a new or a demo's own --out")
    with claim(out, resume=True, what="demo", log=log):
        return _demo(out, patient, seconds, seed, progress, log)


def _demo(out: Path, patient: str, seconds: float, seed: int, progress, log) -> dict:
    import shutil

    from control.closed_loop.session import run_session_to_dir
    from control.experiments.train import run
    from twin.render import RenderUnavailable
    from twin.run import run_script_to_dir

    tracking = run_script_to_dir("listening", out / "twin_listening", seconds=seconds, seed=seed,
                                 progress=progress("demo: twin listening"))
    log(f"twin ran 'listening' for {tracking['seconds']:.0f} s; worst joint tracking RMS "
        f"{tracking['tracking_rms_deg_max']:.3f} deg")
    log(f"logs and wear report in {out / 'twin_listening'}/ (wear.md, wear.png)")
    policy_dir = out / "policy"
    cfg = demo_policy_config(seed)
    shutil.rmtree(policy_dir, ignore_errors=True)  # a demo's own policy (checked above): one folder, one run
    summary = run(cfg, policy_dir)
    log(f"trained a CEM timing policy (3000 episodes, {summary['wall_s']:.0f} s): evaluation return "
        f"{summary['first_evaluation_return']:.2f} -> {summary['final_evaluation_return']:.2f}; {policy_dir}/")
    policy = str(policy_dir / "final.pt")
    loop_dir = out / "closed_loop"
    try:
        from control.closed_loop.video import write_rendered_session

        video = out / "interview.mp4"
        rendered = render_demo_video(patient, video, policy, seed,
                                     progress=progress("demo: rendering the closed-loop interview"), notice=log)
    except RenderUnavailable as exc:
        log(f"no video: {exc}")
        loop = run_session_to_dir(policy, loop_dir, seed=seed, patient_id=patient)
        video, rendered = None, None
    else:
        log(f"rendered {video} ({rendered['frames']} frames, {rendered['duration_s']:.1f} s): the CEM policy "
            f"timing patient {patient}'s interview through the twin, {describe_window(rendered)}")
        loop = write_rendered_session(rendered, policy, loop_dir)
    log(f"closed-loop interview of {loop['patient_id']} under the CEM policy: return {loop['return']:.2f}, "
        f"{loop['mistimed_backchannels']} of {len(loop['backchannels'])} backchannels mistimed, "
        f"{loop['simulated_s']:.0f} s simulated at {loop['real_time_factor']:.0f}x real time")
    for event in loop["safety_events"]:
        log(f"safety: {describe_event(event)}")
    log(f"result.json, transcript.md, audit.jsonl and the wear report (wear.md, wear.png) in {loop_dir}/")
    return {"tracking": tracking, "training": summary, "video": None if video is None else str(video),
            "closed_loop": loop}
