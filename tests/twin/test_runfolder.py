"""One owner per output folder: refused, resumed or moved aside; a live owner's lock refuses a
second writer by name; a dead owner's lock is taken over."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from twin.runfolder import LOCK_NAME, FolderError, FolderLock, claim


def test_a_new_folder_is_created_and_locked_by_this_process(tmp_path):
    out = tmp_path / "a" / "b"
    lock = claim(out)
    owner = json.loads((out / LOCK_NAME).read_text())
    assert owner["pid"] == os.getpid() and owner["host"] and owner["started"]
    lock.release()
    assert out.is_dir() and (out / LOCK_NAME).read_text() == ""  # emptied, not unlinked (see below)


def test_a_second_writer_is_refused_with_the_owner_named(tmp_path):
    with claim(tmp_path / "run"):
        with pytest.raises(FolderError, match=f"in use by pid {os.getpid()} on "):
            claim(tmp_path / "run", resume=True)
        with pytest.raises(FolderError, match="in use by"):
            claim(tmp_path / "run", overwrite=True)  # not moved aside under its owner either


def test_a_folder_holding_a_run_is_refused_resumed_or_moved_aside(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    with pytest.raises(FolderError, match=r"is not empty \(summary.json\): a run is never written over; rerun with --resume"):
        claim(out)
    assert (out / "summary.json").read_text() == "{}" and not (out / LOCK_NAME).exists()  # refused: no lock made
    with claim(out, resume=True):
        assert (out / "summary.json").exists()
    logged = []
    with claim(out, overwrite=True, log=logged.append):
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("run.replaced-")]
    assert len(aside) == 1 and (aside[0] / "summary.json").read_text() == "{}"
    assert not (aside[0] / LOCK_NAME).exists() and "moved aside" in logged[0]
    with pytest.raises(FolderError, match="exclude each other"):
        claim(out, resume=True, overwrite=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(FolderError, match="not a folder"):
        claim(tmp_path / "file")


def test_an_empty_folder_or_a_stale_lock_alone_is_taken_without_flags(tmp_path):
    (tmp_path / "empty").mkdir()
    claim(tmp_path / "empty").release()
    stale = tmp_path / "stale"
    stale.mkdir()
    (stale / LOCK_NAME).write_text(json.dumps({"pid": 999999999, "host": "elsewhere", "command": "x"}))
    with claim(stale) as lock:
        assert lock.took_over["pid"] == 999999999


def test_the_lock_of_a_killed_owner_is_taken_over(tmp_path):
    out = tmp_path / "run"
    code = ("import os, signal, sys; from twin.runfolder import claim; claim(sys.argv[1]); "
            "os.kill(os.getpid(), signal.SIGKILL)")
    proc = subprocess.run([sys.executable, "-c", code, str(out)], check=False)
    assert proc.returncode == -9
    dead = json.loads((out / LOCK_NAME).read_text())["pid"]
    (out / "config.json").write_text("{}")  # its unfinished run
    logged = []
    with claim(out, resume=True, log=logged.append) as lock:
        assert lock.took_over["pid"] == dead
        assert json.loads((out / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert f"pid {dead}" in logged[0] and "no longer runs" in logged[0]


def test_releasing_a_lock_never_frees_a_newer_owner(tmp_path):
    """A folder renamed under its owner, and a new owner of the old name: the first owner's
    release leaves the second's lock alone (an unlink-on-release would free it)."""
    (tmp_path / "F").mkdir()
    first = FolderLock(tmp_path / "F").acquire()
    (tmp_path / "F").rename(tmp_path / "G")
    second = claim(tmp_path / "F")
    first.release()
    with pytest.raises(FolderError, match=f"in use by pid {os.getpid()}"):
        claim(tmp_path / "F", resume=True)
    second.release()


def test_a_refused_command_leaves_a_stale_lock_for_the_next_owner_to_report(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / LOCK_NAME).write_text(json.dumps({"pid": 999999999, "host": "elsewhere", "command": "x"}))
    with pytest.raises(FolderError, match="is not empty"):
        claim(out)
    assert json.loads((out / LOCK_NAME).read_text())["pid"] == 999999999  # not rewritten by a refusal


def test_a_lock_removed_and_recreated_meanwhile_is_not_shared(tmp_path):
    """The owner's lock file, unlinked at release, is locked again by inode, never twice."""
    first = FolderLock(tmp_path).acquire()
    first.release()
    second = FolderLock(tmp_path).acquire()
    with pytest.raises(FolderError, match="in use"):
        FolderLock(tmp_path).acquire()
    second.release()
