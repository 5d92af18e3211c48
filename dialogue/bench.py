"""Text interviews per second: event-level timing only, no physics, no rendering."""

from __future__ import annotations

import time

import numpy as np

from dialogue.cohort import generate_cohort
from dialogue.interview import Interview
from dialogue.patient import PatientAgent


def bench_interviews(n: int = 50, seed: int = 0) -> dict[str, float]:
    if n < 1:
        raise ValueError("--interviews must be >= 1")
    cohort = generate_cohort(seed=seed)
    rng = np.random.default_rng(seed)
    patients = [cohort.patients[i % len(cohort.patients)] for i in range(n)]
    durations = []
    start = time.perf_counter()
    for patient in patients:
        durations.append(Interview(PatientAgent(patient, rng), rng).run()["duration_s"])
    elapsed = time.perf_counter() - start
    return {"interviews_per_second": n / elapsed, "mean_duration_s": float(np.mean(durations))}
