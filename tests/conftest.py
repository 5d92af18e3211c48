import os

os.environ.setdefault("MUJOCO_GL", "egl")
# The default run simulates on the fast physics preset (implicitfast at 5 ms, about 3x quicker)
# so that closed-loop sessions stay cheap; the tests of physical figures (limits, the presets'
# accuracy, system identification) name their physics. AMECA_SIM_PHYSICS=accurate runs all on
# the model's own.
os.environ.setdefault("AMECA_SIM_PHYSICS", "fast")

from hypothesis import settings  # noqa: E402

# CI replays the same property-test examples on every run (reproducible results); local runs
# keep drawing new ones, which is where new edge cases get found.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def gl():
    """Skips the test, with the reason, where no off-screen GL context can be made."""
    from twin.render import RenderUnavailable, check_gl

    try:
        check_gl()
    except RenderUnavailable as exc:
        pytest.skip(f"no off-screen GL: {exc}")
