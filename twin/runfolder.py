"""One owner per output folder: a lock file naming the owning process, and the rules for an
existing folder (refuse it, ``resume`` it, or ``overwrite`` it by moving it aside first).

The lock is ``FOLDER/.lock``: a JSON record of the owner (pid, host, command, start time) held
under an exclusive ``flock`` for the owner's lifetime. The kernel drops a ``flock`` when its
holder dies, however it dies, so a lock left by a dead process is recognised as stale and
taken over; a live owner's lock refuses a second writer with a line naming it. Where the
filesystem has no ``flock`` (some network mounts), a lock on this host whose process is gone
counts as stale; one held on another host is never taken over silently.
"""

from __future__ import annotations

import datetime
import errno
import json
import os
import socket
import sys
from pathlib import Path

LOCK_NAME = ".lock"


class FolderError(ValueError):
    """An output folder that cannot be used as asked (in use, holding another run, not a folder)."""


def _owner_text(owner: dict) -> str:
    command = owner.get("command") or "?"
    return (f"pid {owner.get('pid', '?')} on {owner.get('host', '?')} ({command[:120]}, since "
            f"{owner.get('started', '?')})")


def _read_owner(path: Path) -> dict:
    try:
        value = json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def _process_alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


class FolderLock:
    """An exclusive lock on ``folder`` held by this process until ``release`` (or its death)."""

    def __init__(self, folder: str | os.PathLike[str], command: str | None = None):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command if command is not None else " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
        self.fd: int | None = None
        self.took_over: dict | None = None  # the stale owner this lock replaced

    def acquire(self) -> FolderLock:
        import fcntl

        for _ in range(20):  # the lock file may be unlinked and recreated by an owner between our steps
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise FolderError(f"{self.folder} is in use by {_owner_text(_read_owner(self.path))}; wait for it "
                                  "to finish or stop it") from None
            except OSError as error:
                if error.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                    os.close(fd)
                    raise
                self._no_flock(fd)  # raises if a live owner holds it
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # we locked a file its owner has just removed; lock the current one
                os.close(fd)
                continue
            previous = _read_owner(self.path)
            self.took_over = previous or None
            record = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                      "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
            os.fsync(fd)
            self.fd = fd
            return self
        raise FolderError(f"{self.path}: could not take the lock (it keeps being replaced)")

    def _no_flock(self, fd: int) -> None:
        owner = _read_owner(self.path)
        if not owner:
            return
        if owner.get("host") != socket.gethostname():
            os.close(fd)
            raise FolderError(f"{self.folder} is locked by {_owner_text(owner)} and this filesystem cannot tell "
                              f"whether it still runs; if it does not, delete {self.path}")
        if _process_alive(owner.get("pid")) and owner.get("pid") != os.getpid():
            os.close(fd)
            raise FolderError(f"{self.folder} is in use by {_owner_text(owner)}; wait for it to finish or stop it")

    def release(self) -> None:
        """Empty the record and drop the lock. The file stays: unlinking it could remove the lock
        file of a newer owner (a folder renamed meanwhile, or taken over)."""
        if self.fd is None:
            return
        try:
            os.ftruncate(self.fd, 0)
        finally:
            os.close(self.fd)
            self.fd = None

    def owner(self) -> dict | None:
        """The live owner's record if another process holds the lock, else None (nothing written)."""
        import fcntl

        try:
            fd = os.open(self.path, os.O_RDONLY)
        except FileNotFoundError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read_owner(self.path) or {}
        except OSError:  # no flock here: judge by the record
            owner = _read_owner(self.path)
            same_host = owner.get("host") == socket.gethostname()
            return owner if owner and (not same_host or _process_alive(owner.get("pid"))) else None
        finally:
            os.close(fd)
        return None

    def __enter__(self) -> FolderLock:
        return self if self.fd is not None else self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def holds_anything(folder: Path) -> bool:
    """Whether ``folder`` holds a file other than its lock (empty sub-folders do not count)."""
    return folder.is_dir() and any(p.name != LOCK_NAME and not p.is_dir() for p in folder.rglob("*"))


def _contents(folder: Path, shown: int = 3) -> str:
    names = sorted(p.name for p in folder.iterdir() if p.name != LOCK_NAME)
    return ", ".join(names[:shown]) + (f" and {len(names) - shown} more" if len(names) > shown else "")


def aside_name(folder: Path) -> Path:
    """Where ``--overwrite`` moves an existing folder: ``NAME.replaced-YYYYmmdd-HHMMSS[-k]`` beside it."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    candidate = folder.with_name(f"{folder.name}.replaced-{stamp}")
    k = 1
    while candidate.exists():
        candidate = folder.with_name(f"{folder.name}.replaced-{stamp}-{k}")
        k += 1
    return candidate


def claim(folder: str | os.PathLike[str], resume: bool = False, overwrite: bool = False,
          what: str = "run", log=None, command: str | None = None, resumable: bool = True,
          inputs=()) -> FolderLock:
    """Create or take ``folder`` for writing and lock it; returns the held lock.

    An existing folder that holds anything is refused unless ``resume`` (the caller then keeps
    what it can check and redoes the rest) or ``overwrite`` (it is first moved aside, see
    ``aside_name``). A folder locked by a live process is refused either way. ``resumable``:
    whether the command has a ``--resume`` to suggest; ``inputs``: paths the command reads, never
    moved aside with the folder."""
    folder = Path(folder)
    if resume and overwrite:
        raise FolderError("--resume and --overwrite exclude each other: keep the finished runs, or move them aside")
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{folder} exists and is not a folder")
    if holds_anything(folder):
        if not (resume or overwrite):  # refused: look at the lock without taking it
            owner = FolderLock(folder).owner()
            if owner is not None:
                raise FolderError(f"{folder} is in use by {_owner_text(owner)}; wait for it to finish or stop it")
            hint = "rerun with --resume to continue it, with --overwrite" if resumable else "rerun with --overwrite"
            raise FolderError(f"{folder} is not empty ({_contents(folder)}): a {what} is never written over; {hint} "
                              "to move it aside first, or choose another --out")
        if overwrite:
            here = folder.resolve()
            for path in inputs:
                target = Path(path).resolve()
                if target == here or here in target.parents:
                    raise FolderError(f"{folder} holds this command's own input {path}; --overwrite would move it "
                                      "aside: choose another --out")
        lock = FolderLock(folder, command).acquire()  # refuses a live owner
        if resume:
            _say_took_over(lock, log)
            return lock
        try:
            target = aside_name(folder.resolve())
            folder.rename(target)
        except OSError as error:
            lock.release()
            raise FolderError(f"{folder}: cannot move it aside ({error.strerror or error})") from None
        lock.release()  # its lock file went aside with the folder
        (target / LOCK_NAME).unlink(missing_ok=True)
        if log:
            log(f"{folder}: the earlier contents were moved aside to {target}")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FolderError(f"{folder}: cannot create the folder ({error.strerror or error})") from None
    lock = FolderLock(folder, command).acquire()
    _say_took_over(lock, log)
    return lock


def _say_took_over(lock: FolderLock, log) -> None:
    if lock.took_over and log:
        log(f"{lock.folder}: took over the lock left by {_owner_text(lock.took_over)}, which no longer runs")
