import os

import pytest

if os.environ.get("CI"):
    import libsumo  # noqa: F401  (CI installs the [sumo] extra: a missing SUMO fails, it is never skipped)
else:
    pytest.importorskip("libsumo", reason="the SUMO crosswalk needs the optional extra numerla[sumo]")


@pytest.fixture
def make_env():
    """Build SUMO crosswalk envs; every one is closed after the test (libsumo: one per process)."""
    from runtime.scenarios.sumo_crosswalk.env import SumoCrosswalkEnv

    made = []

    def make(render_mode=None, **config):
        env = SumoCrosswalkEnv(config, render_mode=render_mode)
        made.append(env)
        return env

    yield make
    for env in made:
        env.close()
