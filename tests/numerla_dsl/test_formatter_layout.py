"""`numerla fmt`'s layout: wrapping at the line width, comments kept beside what they annotate."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.formatter import format_text
from tests.strategies import ruleset_text

HEAD = "ruleset w\nmode {\n  d_car : real [0, 120]\n  v_car : real [0, 20]\n  light : {red, green}\n}\naction throttle : {1, 0, -1}\n\n"


def test_per_conjunct_comments_stay_beside_their_conjunct() -> None:
    text = HEAD + (
        "rule near:\n"
        "  when d_car < 10      # close to the line\n"
        "    and v_car > 3      # and fast\n"
        "    # the light matters only when close\n"
        "    and (light == red or   # red\n"
        "         v_car > 15)       # or too fast anyway\n"
        "  allow throttle <= 0  # brake\n\n"
        "fallback throttle = -1\n"
    )
    out = format_text(text)
    assert out.endswith(
        "rule near:\n"
        "  when d_car < 10  # close to the line\n"
        "    and v_car > 3  # and fast\n"
        "    # the light matters only when close\n"
        "    and (\n"
        "      light == red  # red\n"
        "      or v_car > 15  # or too fast anyway\n"
        "    )\n"
        "  allow throttle <= 0  # brake\n\n"
        "fallback throttle = -1\n"
    )
    assert format_text(out) == out


def test_long_lines_wrap_at_the_width_and_short_ones_join() -> None:
    conjuncts = [f"d_car >= {k}" for k in range(12)]
    text = HEAD + f"rule many:\n  when {' and '.join(conjuncts)}\n  allow *\n\nfallback throttle = -1\n"
    out = format_text(text)
    assert "  when d_car >= 0\n    and d_car >= 1\n" in out and max(map(len, out.splitlines())) <= 100
    assert f"  when {' and '.join(conjuncts)}\n" in format_text(text, line_width=200)
    rejoined = out.replace("\n    and ", " and ")  # a broken line that fits is joined again
    assert format_text(rejoined, line_width=200) == format_text(text, line_width=200)


def test_allowed_sets_and_fallbacks_break_after_commas() -> None:
    text = HEAD.replace("action throttle : {1, 0, -1}", "action throttle : {1, 0, -1}\nparam target_speed : real [0, 15]") + (
        "rule r:\n  when d_car < 10\n  allow throttle <= 0, target_speed <= v_car / 2 + 3\n\n"
        "fallback throttle = -1, target_speed = 0\n"
    )
    out = format_text(text, line_width=40)
    assert "  allow throttle <= 0,\n    target_speed <= v_car / 2 + 3\n" in out
    assert "fallback throttle = -1, target_speed = 0\n" in out  # 40 characters: it fits
    assert "fallback throttle = -1,\n  target_speed = 0\n" in format_text(text, line_width=39)
    assert format_text(out, line_width=40) == out


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=ruleset_text(), width=st.integers(40, 120))
def test_any_width_is_idempotent_keeps_comments_and_meaning(text: str, width: int) -> None:
    once = format_text(text, line_width=width)  # raises if the meaning or the comments changed
    assert format_text(once, line_width=width) == once
    assert sorted(line[line.index("#"):] for line in once.splitlines() if "#" in line) == sorted(
        line[line.index("#"):].rstrip() for line in text.splitlines() if "#" in line
    )
