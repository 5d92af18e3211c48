"""Decision side of ameca-sim: the Gymnasium environment, learners, experiments and the CLI."""

import control.env  # noqa: F401  (registers AmecaInterview-v0)
