"""MJCF models shipped with ameca-sim; installed as the ``ameca_models`` package."""
