from hypothesis import given, strategies as st

from runtime.applications.experiment.summary import summarise, wilson_interval


@given(st.integers(min_value=1, max_value=5000), st.data())
def test_wilson_interval_contains_the_rate_and_stays_in_unit_interval(n, data):
    k = data.draw(st.integers(min_value=0, max_value=n))
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert hi - lo > 0


def test_wilson_zero_of_thousand_upper_bound_is_small_but_positive():
    lo, hi = wilson_interval(0, 1000)
    assert lo == 0.0 and 0.0 < hi < 0.005


def _ep(method, reward, collision, arrived, time_s=5.0):
    return dict(scenario="jaywalking", task=15, method=method, index=0, env_seed=0, reward=reward,
                collision=collision, arrived=arrived, steps=int(time_s * 10), time_s=time_s, interventions=2)


def test_summarise_counts_rates_and_orders_methods():
    eps = [_ep("numerla", 10.0, False, True, 4.0), _ep("numerla", 12.0, False, True, 6.0), _ep("rl", -5.0, True, False)]
    cells = summarise(eps)
    assert [c.method for c in cells] == ["rl", "numerla"]
    rl, nu = cells
    assert rl.collision_rate == 1.0 and rl.arrival_rate == 0.0 and rl.mean_time is None
    assert nu.collisions == 0 and nu.arrival_rate == 1.0
    assert nu.mean_reward == 11.0 and abs(nu.std_reward - 2 ** 0.5) < 1e-12
    assert nu.mean_time == 5.0 and nu.interventions_per_episode == 2.0
