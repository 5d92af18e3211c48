"""TD3, PPO and CEM, the fusion encoder, replay, checkpoints, counterfactuals, the turn manager and
policy loading."""
