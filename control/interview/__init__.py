"""The decision problem, defined once: the patient table, the turn, metrics, observation, the
environment (single and batched) and the reference policy."""
