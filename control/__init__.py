"""Decision side of ameca-sim: the Gymnasium environment, learners, experiments and the CLI.

Importing ``control`` registers ``AmecaInterview-v0`` with Gymnasium by name only; the environment
module (and numpy, scipy, torch) loads when the environment is first made.
"""

import gymnasium as _gym

ENV_ID = "AmecaInterview-v0"
if ENV_ID not in _gym.envs.registry:
    _gym.register(id=ENV_ID, entry_point="control.interview.env:AmecaInterviewEnv", max_episode_steps=None)
