"""What every command group shares: the one-line-error parser, argument types, progress bars."""

from __future__ import annotations

import argparse
import sys


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like every other bad input
        self.exit(2, f"ameca-sim: error: {message}\n")


def fail(message: str) -> int:
    print(f"ameca-sim: error: {message}", file=sys.stderr)
    return 2


def progress(label: str):
    """A progress callback (done, total) drawing a bar on stderr when it is a terminal."""
    if not sys.stderr.isatty():
        return None
    from rich.progress import Progress

    bar = Progress(transient=True)
    task = None

    def update(done: float, total: float) -> None:
        nonlocal task
        if task is None:
            bar.start()
            task = bar.add_task(label, total=total)
        bar.update(task, completed=done)
        if done >= total:
            bar.stop()

    return update


def grid_progress(label: str):
    """A progress callback (runs done, runs in all, the slowest running run) drawing one bar for a
    whole grid on stderr when it is a terminal (the log lines say the same otherwise)."""
    if not sys.stderr.isatty():
        return None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
                   TimeElapsedColumn(), TextColumn("{task.fields[slowest]}"), transient=True)
    task = None

    def update(done: int, total: int, slowest: str) -> None:
        nonlocal task
        if task is None:
            bar.start()
            task = bar.add_task(label, total=total, slowest="")
        bar.update(task, completed=done, slowest=slowest)
        if done >= total:
            bar.stop()

    return update


MOVE_ASIDE = "move an existing output folder aside (to OUT.replaced-DATE) first"


def keep_options(cmd, overwrite_help: str = MOVE_ASIDE, resume_help: str | None = None) -> None:
    """``--overwrite`` and, for a command that can resume, ``--resume`` (they exclude each other)."""
    if resume_help is None:
        cmd.add_argument("--overwrite", action="store_true", help=overwrite_help)
        return
    keep = cmd.add_mutually_exclusive_group()
    keep.add_argument("--resume", action="store_true", help=resume_help)
    keep.add_argument("--overwrite", action="store_true", help=overwrite_help)


def executor_options(cmd, scheduler_help: str) -> None:
    """``--executor`` and ``--scheduler`` (``control.experiments.executors``)."""
    cmd.add_argument("--executor", choices=("local", "dask"), default="local",
                     help="local worker processes (default) or Dask (pip install -e \".[dask]\"): an ephemeral "
                          "LocalCluster on 127.0.0.1, or the cluster at --scheduler")
    cmd.add_argument("--scheduler", default=None, metavar="ADDRESS", help=scheduler_help)


def log(line: str) -> None:
    print(line, flush=True)


def size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size must look like 640x480, got {text!r}") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise ValueError(f"--size must be between 16x16 and 4096x4096, got {text!r}")
    return width, height


def _whole_number_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    return _whole_number_at_least(text, 1)


def non_negative_int(text: str) -> int:
    return _whole_number_at_least(text, 0)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def unit_interval(text: str) -> float:
    value = positive_float(text) if text.strip() not in ("0", "0.0") else 0.0
    if value > 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {value}")
    return value


def seeds(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if any(v < 0 for v in values):
        raise argparse.ArgumentTypeError(f"seeds must be >= 0, got {text!r}")
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"seeds repeat in {text!r}")
    return values


def hardware_weight(text: str) -> float:
    from control.interview.batched import check_hardware_weight

    try:
        return check_hardware_weight(float(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def weights(text: str) -> tuple[float, ...]:
    values = tuple(hardware_weight(x) for x in text.split(","))
    if len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"weights repeat in {text!r}")
    return values


def print_tables(*tables) -> None:
    for table in tables:
        print(f"\n{table.title}\n")
        print(table.markdown())
