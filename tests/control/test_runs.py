"""Runs that are never lost: one owner and one configuration per run folder, nothing created
before the arguments are checked, and no worker outliving a killed study."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from control.cli import main


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".lock"}


def _cli(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "control.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kwargs)


def test_a_second_train_into_a_finished_run_is_refused_and_the_run_kept(tmp_path, capsys):
    """The issue's repro: a finished CEM run, then a TD3 run without the turn manager into the same
    folder, killed after a few seconds. The second is refused at once and the first stays whole."""
    out = tmp_path / "T"
    assert main(["train", "--algo", "cem", "--episodes", "100", "--out", str(out)]) == 0
    before = _digests(out)
    proc = _cli("train", "--algo", "td3", "--episodes", "3000", "--no-turn-manager", "--out", str(out))
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 2 and "is not empty" in err and "--resume" in err, err
    assert _digests(out) == before
    from control.closed_loop.session import policy_from

    assert policy_from(str(out / "final.pt")).manager.enabled  # the CEM run's own config, turn manager on

    # --resume keeps the finished run of the same configuration, refuses another configuration
    assert main(["train", "--algo", "cem", "--episodes", "100", "--out", str(out), "--resume"]) == 0
    assert "finished; kept" in capsys.readouterr().out and _digests(out) == before
    assert main(["train", "--algo", "cem", "--episodes", "50", "--out", str(out), "--resume"]) == 2
    assert "different configuration" in capsys.readouterr().err and _digests(out) == before
    # --overwrite moves it aside, whole, and trains afresh
    assert main(["train", "--algo", "cem", "--episodes", "50", "--out", str(out), "--overwrite"]) == 0
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("T.replaced-")]
    assert len(aside) == 1 and _digests(aside[0]) == before
    assert json.loads((out / "summary.json").read_text())["episodes"] == 50


@pytest.mark.parametrize("argv", [["train", "--seed", "-1"], ["train", "--episodes", "0"],
                                  ["study", "--seeds", "0,-1"], ["study", "--scheduler", "tcp://127.0.0.1:9"],
                                  ["train", "--resume", "--overwrite"], ["tradeoff", "--twin-sessions", "-1"],
                                  ["study", "--executor", "ray"]])
def test_nothing_is_created_before_the_arguments_are_checked(tmp_path, argv, capsys):
    out = tmp_path / "never"
    try:
        code = main([*argv, "--out", str(out)])
    except SystemExit as exit_info:
        code = exit_info.code
    assert code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert err.startswith("ameca-sim: error:") and err.count("\n") == 1, err


def _wait_for(predicate, seconds: float, proc: subprocess.Popen | None = None) -> bool:
    deadline = time.time() + seconds
    while time.time() < deadline:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.1)
    return False


SLOW_STUDY = ["--algos", "td3", "--seeds", "0,1", "--episodes", "3000", "--jobs", "2"]


def test_a_second_writer_to_a_study_folder_is_refused_naming_the_owner(tmp_path, capsys):
    out = tmp_path / "study"
    proc = _cli("study", "--out", str(out), *SLOW_STUDY)
    try:
        assert _wait_for(lambda: (out / ".lock").exists() and (out / ".lock").read_text().strip(), 60, proc)
        assert main(["study", "--out", str(out), "--resume", *SLOW_STUDY]) == 2
        err = capsys.readouterr().err
        assert f"is in use by pid {proc.pid} on " in err and "study" in err, err
        assert main(["study", "--out", str(out), "--overwrite", *SLOW_STUDY]) == 2  # not moved from under it
        assert "in use by" in capsys.readouterr().err and out.exists()
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"  # a zombie has exited; only its parent's reaping is left


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc (Linux)")
def test_workers_die_with_a_sigkilled_study(tmp_path):
    """A local study's main process killed by SIGKILL (no handler runs): its two workers, and the
    resource tracker they share, are gone within 10 s."""
    out = tmp_path / "study"
    proc = _cli("study", "--out", str(out), *SLOW_STUDY)
    try:
        running = lambda: len(list((out / ".attempts").glob("*/progress.json"))) == 2  # noqa: E731
        assert _wait_for(running, 120, proc), "the two runs never started"
        workers = _descendants(proc.pid)
        assert len(workers) >= 2, workers
        os.kill(proc.pid, signal.SIGKILL)  # the main process alone, as an OOM killer or `kill -9` would
        proc.wait()
        assert _wait_for(lambda: not any(_alive(p) for p in workers), 10), \
            f"still alive 10 s after the study was killed: {sorted(p for p in workers if _alive(p))}"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    # the folder resumes: the killed runs' tries are discarded, nothing half-written is kept
    assert not list((out / "runs").glob("*"))


def test_resume_never_clears_a_folder_that_is_not_a_run(tmp_path, capsys):
    out = tmp_path / "mine"
    (out / "sub").mkdir(parents=True)
    (out / "notes.txt").write_text("precious")
    assert main(["train", "--algo", "cem", "--episodes", "64", "--out", str(out), "--resume"]) == 2
    assert "does not hold a run" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "precious" and (out / "sub").is_dir()


def test_local_workers_failing_end_in_one_line_and_dying_workers_are_retried_boundedly():
    """A task that raises stops the grid with one TaskFailed line; a worker that dies breaks the
    pool, which is rebuilt for the unfinished tasks at most RETRIES times."""
    from control.experiments.executors import RETRIES, Task, TaskFailed, run_tasks

    with pytest.raises(TaskFailed, match=r"^bad failed: ValueError: invalid literal"):
        run_tasks([Task("bad", int, ("x",)), Task("slow", time.sleep, (30,))], "local", jobs=2)
    started = time.time()
    with pytest.raises(TaskFailed, match=rf"a worker process died {RETRIES + 1} times .* running dies"):
        run_tasks([Task("dies", os._exit, (9,)), Task("fine", abs, (-1,))], "local", jobs=2)
    assert time.time() - started < 120


def test_overwrite_never_moves_the_commands_own_inputs_aside(tmp_path, capsys):
    run = tmp_path / "res" / "policy"
    assert main(["train", "--algo", "cem", "--episodes", "64", "--out", str(run)]) == 0
    assert main(["compare", "--policy", str(run / "final.pt"), "--episodes", "8", "--constant-episodes", "8", "--selection-episodes", "16",
                 "--out", str(tmp_path / "res"), "--overwrite"]) == 2
    assert "holds this command's own input" in capsys.readouterr().err and (run / "final.pt").exists()
