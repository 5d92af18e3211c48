"""Helpers shared by the study tests."""

from __future__ import annotations


def reduced_study():
    from contextlib import ExitStack
    from functools import partial
    from unittest import mock

    from control.experiments import paired, studies

    # CEM budgeted by the episodes asked (not the preset's generations of 1 024 episodes each)
    small = {**studies.PRESETS["quick"], "paired_episodes": 32, "constant_episodes": 8, "heldout_episodes": 32,
             "cem_generations": None}
    stack = ExitStack()
    stack.enter_context(mock.patch.dict(studies.PRESETS, {"quick": small}))
    stack.enter_context(mock.patch.object(paired, "best_constant",
                                          partial(paired.best_constant, candidates=12, refine_rounds=1)))
    stack.enter_context(mock.patch.object(paired, "static_cem", partial(paired.static_cem, generations=3, population=16)))
    # the baselines searched once each and chosen on 64 training episodes
    select = paired._selection_returns
    stack.enter_context(mock.patch.object(paired, "compare", partial(paired.compare, search_seeds=1)))
    stack.enter_context(mock.patch.object(paired, "_selection_returns",
                                          lambda rows, episodes, seed: select(rows, 64, seed)))
    return stack
