from runtime.applications.experiment.plan import Plan


def test_methods_share_environment_seeds_within_a_cell():
    specs = Plan(seed=3, episodes=5).episode_specs()
    by_method: dict[str, list[int]] = {}
    for s in specs:
        if (s.scenario, s.task) == ("jaywalking", 25):
            by_method.setdefault(s.method, []).append(s.env_seed)
    assert by_method["rl"] == by_method["cola"] == by_method["numerla"]
    assert len(set(by_method["rl"])) == 5


def test_seed_reproduces_and_differs():
    a = Plan(seed=1, episodes=4).episode_specs()
    assert a == Plan(seed=1, episodes=4).episode_specs()
    assert [s.env_seed for s in a] != [s.env_seed for s in Plan(seed=2, episodes=4).episode_specs()]


def test_cells_get_distinct_seed_streams():
    specs = Plan(seed=0, episodes=3, methods=("rl",)).episode_specs()
    seeds = {(s.scenario, s.task): tuple(x.env_seed for x in specs if (x.scenario, x.task) == (s.scenario, s.task)) for s in specs}
    assert len(set(seeds.values())) == 6


def test_chunks_cover_every_episode_once_and_stay_in_one_cell():
    plan = Plan(seed=0, episodes=7, tasks=(15,), methods=("rl", "numerla"))
    chunks = plan.chunks(3)
    flat = [s for c in chunks for s in c]
    assert sorted(flat, key=repr) == sorted(plan.episode_specs(), key=repr)
    for c in chunks:
        assert len({(s.scenario, s.task, s.method) for s in c}) == 1
        assert 1 <= len(c) <= 3
