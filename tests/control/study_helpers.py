"""Helpers shared by the study tests."""

from __future__ import annotations


def reduced_study():
    from contextlib import ExitStack
    from functools import partial
    from unittest import mock

    from control.experiments import paired, studies

    small = {**studies.PRESETS["quick"], "paired_episodes": 32, "constant_episodes": 8, "heldout_episodes": 32}
    stack = ExitStack()
    stack.enter_context(mock.patch.dict(studies.PRESETS, {"quick": small}))
    stack.enter_context(mock.patch.object(paired, "best_constant",
                                          partial(paired.best_constant, candidates=12, refine_rounds=1)))
    stack.enter_context(mock.patch.object(paired, "static_cem", partial(paired.static_cem, generations=3, population=16)))
    return stack
