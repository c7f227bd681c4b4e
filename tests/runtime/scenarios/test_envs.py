"""The `--env` hook: one name picks the gymnasium id and the assets trained on that simulator."""

import pytest
from typer.testing import CliRunner

from runtime.applications.cli import app
from runtime.scenarios.envs import DEFAULT_ENV, ENVS, get_env
from runtime.applications.experiment.plan import Plan


def test_each_env_has_its_own_assets_and_a_registered_id():
    import gymnasium as gym

    import runtime  # noqa: F401  (registers the envs)

    assert DEFAULT_ENV == "highway" and set(ENVS) == {"highway", "sumo"}
    for choice in ENVS.values():
        assert choice.env_id in gym.registry
    highway, sumo = ENVS["highway"], ENVS["sumo"]
    assert len({highway.policy_path, sumo.policy_path}) == 2
    assert len({highway.data_path, sumo.data_path}) == 2
    assert highway.policy_path.is_file() and highway.data_path.is_file()


def test_unknown_env_names_the_choices():
    with pytest.raises(ValueError, match="highway, sumo"):
        get_env("carla")


def test_plan_carries_the_env_into_every_episode_and_keeps_the_seeds():
    highway = Plan(seed=4, episodes=3).episode_specs()
    sumo = Plan(seed=4, episodes=3, env="sumo").episode_specs()
    assert {s.env for s in highway} == {"highway"} and {s.env for s in sumo} == {"sumo"}
    assert [s.env_seed for s in highway] == [s.env_seed for s in sumo]  # common random numbers across simulators


@pytest.mark.parametrize("command", ["collect", "train", "reproduce"])
def test_an_unknown_env_is_a_usage_error(command, tmp_path):
    result = CliRunner().invoke(app, [command, "--env", "carla", "--out", str(tmp_path / "x")])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
