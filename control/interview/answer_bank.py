"""The answer bank: what the text level's words do at the event level, precomputed.

The batched environment (``control.interview.batched``) cannot compose and read free-text answers at
50 000 steps per second (one ``interpret`` call costs ~0.7 ms here). Everything in an answer that
depends on the words is therefore drawn once, offline, by the text patient's own composer
(``PatientAgent.compose`` / ``cut``) and read by the real interpreter, and stored here:

* cells: item (25) x kind (answer, clarification) x reported level (vague, or one of the scale's
  levels) x hedged (no, yes) x structure (0-2 elaborations x digression none / before / after);
* ``ENTRIES`` answers per cell (phrase, topic lead and elaboration choices drawn);
* per answer and per unit count K it can be spoken in (``dialogue.patient.unit_range``), one cut
  into K units: each unit's syllables and whether it ends a sentence;
* per prefix of those units (what the robot heard when it took the turn after unit j): the
  interpreter's posterior over the levels (quantised to 1/255) and its level (-1: no usable level).

At run time the environment draws, per exchange and with the patient's own probabilities, the
disclosure outcome, the hedge, the structure, the entry and K, exactly as the text patient does,
and only the timing (rates, pauses, cues) is drawn fresh. Left out: crisis sentences (the
environment never stops an interview; the safety layer is tested at the text level).

Rebuild (about a minute on 2 cores): ``python -m control.interview.answer_bank``. The file is deterministic
given ``seed``; a test rebuilds a sample of cells and compares.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from dialogue.instruments import PCLC, PHQ8
from dialogue.interpreter import interpret
from dialogue.patient import CUT_WEIGHTS, MAX_UNITS, PatientAgent, count_syllables, unit_range
from twin.atomic import atomic_write_bytes

BANK_PATH = Path(__file__).with_name("data") / "answer_bank.npz"
FORMAT = "ameca-sim/answer-bank/1"
ITEMS = PHQ8.items + PCLC.items
KINDS = ("answer", "clarification")
STRUCTURES = tuple((n, where) for n in (0, 1, 2) for where in ("none", "before", "after"))
MAX_REPORTED = 1 + max(len(PHQ8.levels), len(PCLC.levels))  # vague + levels
MAX_LEVELS = max(len(PHQ8.levels), len(PCLC.levels))
ENTRIES = 4


def cell_index(item: int, kind: int, reported: int, hedged: int, structure: int) -> int:
    """Flat index of a cell; ``reported`` is 0 for a vague answer, 1 + level index otherwise."""
    return (((item * len(KINDS) + kind) * MAX_REPORTED + reported) * 2 + hedged) * len(STRUCTURES) + structure


N_CELLS = cell_index(len(ITEMS) - 1, len(KINDS) - 1, MAX_REPORTED - 1, 1, len(STRUCTURES) - 1) + 1


def _cells() -> list[tuple[int, int, int, int, int]]:
    out = []
    for i, item in enumerate(ITEMS):
        n_levels = len((PHQ8 if item.instrument == "phq8" else PCLC).levels)
        for k, kind in enumerate(KINDS):
            for r in range(1 + n_levels):
                for h in (0, 1):
                    for s, (n_extra, _) in enumerate(STRUCTURES):
                        if kind == "clarification" and n_extra > 1:
                            continue  # a clarification has at most one elaboration: never drawn
                        out.append((i, k, r, h, s))
    return out


def decode_cell(index: int) -> tuple[int, int, int, int, int]:
    """``cell_index`` inverted: (item, kind, reported, hedged, structure)."""
    index, s = divmod(int(index), len(STRUCTURES))
    index, h = divmod(index, 2)
    index, r = divmod(index, MAX_REPORTED)
    i, k = divmod(index, len(KINDS))
    return i, k, r, h, s


def _compose_cell(cell: tuple[int, int, int, int, int], seed: int):
    """The cell's answers in the order the bank draws them: per entry (entry, least, most,
    {K: the answer cut into K units})."""
    from control.interview.problem import default_cohort  # the carrier patient: only its generator is used

    i, k, r, h, s = cell
    item = ITEMS[i]
    inst = PHQ8 if item.instrument == "phq8" else PCLC
    agent = PatientAgent(default_cohort(276, 0).patients[0], np.random.default_rng(0))
    agent = agent.composer(np.random.default_rng([seed, cell_index(i, k, r, h, s)]))
    reported = None if r == 0 else int(inst.levels[r - 1])
    for e in range(ENTRIES):
        sentences, _ = agent.compose(item, reported, KINDS[k], hedge=bool(h), structure=STRUCTURES[s])
        text = " ".join(sentences)
        words = text.split()
        least, most = unit_range(len(words), sum(CUT_WEIGHTS.get(w[-1], 1.0) > 1.0 for w in words[:-1]))
        yield e, least, most, {n_units: agent.cut(text, n_units) for n_units in range(least, most + 1)}


def unit_texts(cell: int, entry: int, n_units: int, seed: int | None = None) -> list[str]:
    """The words of the bank's answer (``cell``, ``entry``) spoken in ``n_units`` units, composed
    again by the same draws (the bank stores only what the words do: the subtitles of a
    closed-loop video need the words themselves)."""
    seed = int(load()["seed"]) if seed is None else seed
    for e, least, most, cuts in _compose_cell(decode_cell(cell), seed):
        if e == entry:
            if not least <= n_units <= most:
                raise ValueError(f"answer ({cell}, {entry}) is spoken in {least}..{most} units, not {n_units}")
            return cuts[n_units]
    raise ValueError(f"entry {entry} out of range 0..{ENTRIES - 1}")


def _build_cell(args) -> tuple[int, dict]:
    (i, k, r, h, s), seed = args
    item = ITEMS[i]
    inst = PHQ8 if item.instrument == "phq8" else PCLC
    out = {"least": np.zeros(ENTRIES, np.uint8), "most": np.zeros(ENTRIES, np.uint8),
           "syllables": np.zeros((ENTRIES, MAX_UNITS, MAX_UNITS), np.uint8),
           "sentence_end": np.zeros((ENTRIES, MAX_UNITS, MAX_UNITS), bool),
           "posterior": np.zeros((ENTRIES, MAX_UNITS, MAX_UNITS, MAX_LEVELS), np.uint8),
           "level": np.full((ENTRIES, MAX_UNITS, MAX_UNITS), -1, np.int8)}
    reads: dict[str, tuple] = {}
    for e, least, most, cuts in _compose_cell((i, k, r, h, s), seed):
        out["least"][e], out["most"][e] = least, most
        for n_units, units in cuts.items():
            for j, unit in enumerate(units):
                out["syllables"][e, n_units - 1, j] = min(count_syllables(unit), 255)
                out["sentence_end"][e, n_units - 1, j] = unit[-1] in ".?!"
                heard = " ".join(units[:j + 1])
                if heard not in reads:
                    reading = interpret(heard, item.instrument, item)
                    reads[heard] = (reading.posterior, reading.level)
                posterior, level = reads[heard]
                out["posterior"][e, n_units - 1, j, :len(posterior)] = np.round(np.asarray(posterior) * 255)
                out["level"][e, n_units - 1, j] = -1 if level is None else inst.levels.index(level)
    return cell_index(i, k, r, h, s), out


def build(seed: int = 0, processes: int | None = None, cells=None, progress: bool = True) -> dict[str, np.ndarray]:
    """Compose and read every cell (or the given ``cells``); returns the bank's arrays."""
    cells = _cells() if cells is None else list(cells)
    arrays = {"least": np.zeros((N_CELLS, ENTRIES), np.uint8), "most": np.zeros((N_CELLS, ENTRIES), np.uint8),
              "syllables": np.zeros((N_CELLS, ENTRIES, MAX_UNITS, MAX_UNITS), np.uint8),
              "sentence_end": np.zeros((N_CELLS, ENTRIES, MAX_UNITS, MAX_UNITS), bool),
              "posterior": np.zeros((N_CELLS, ENTRIES, MAX_UNITS, MAX_UNITS, MAX_LEVELS), np.uint8),
              "level": np.full((N_CELLS, ENTRIES, MAX_UNITS, MAX_UNITS), -1, np.int8)}
    jobs = [(c, seed) for c in cells]
    processes = processes or min(len(jobs), os.cpu_count() or 1)
    if processes > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(processes) as pool:
            results = pool.imap_unordered(_build_cell, jobs, chunksize=16)
            for n, (index, out) in enumerate(results, 1):
                for key, value in out.items():
                    arrays[key][index] = value
                if progress and n % 500 == 0:
                    print(f"answer bank: {n}/{len(jobs)} cells", file=sys.stderr)
    else:
        for index, out in map(_build_cell, jobs):
            for key, value in out.items():
                arrays[key][index] = value
    arrays["seed"] = np.array(seed)
    arrays["format"] = np.array(FORMAT)
    return arrays


def save(arrays: dict, path: Path = BANK_PATH) -> None:
    import io

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


@lru_cache(maxsize=2)
def load(path: str | Path = BANK_PATH) -> dict[str, np.ndarray]:
    """The bank's arrays; ``posterior`` as float (each row renormalised), ValueError if unusable."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise ValueError(f"answer bank {path} is missing; rebuild it with `python -m control.interview.answer_bank`") from None
    except Exception as exc:
        raise ValueError(f"answer bank {path} is unreadable ({exc}); rebuild it with "
                         "`python -m control.interview.answer_bank`") from None
    if str(arrays.get("format")) != FORMAT or arrays.get("posterior", np.zeros(0)).shape[:1] != (N_CELLS,):
        raise ValueError(f"answer bank {path} does not match this version ({FORMAT}, {N_CELLS} cells); "
                         "rebuild it with `python -m control.interview.answer_bank`")
    post = arrays["posterior"].astype(np.float64)
    total = post.sum(-1, keepdims=True)
    arrays["posterior"] = np.divide(post, total, out=np.zeros_like(post), where=total > 0)
    return arrays


if __name__ == "__main__":  # python -m control.interview.answer_bank
    import time

    start = time.perf_counter()
    bank = build()
    save(bank)
    print(f"answer bank: {len(_cells())} cells x {ENTRIES} answers -> {BANK_PATH} "
          f"({BANK_PATH.stat().st_size / 1e6:.2f} MB) in {time.perf_counter() - start:.0f} s")
