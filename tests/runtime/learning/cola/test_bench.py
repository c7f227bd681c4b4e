"""The `cola` bench group runs and names its figures as the acceptance checks expect (no timing asserted)."""

from __future__ import annotations

import math

from runtime.applications.bench import cola


def test_cola_bench_reports_adapt_step_with_its_baseline() -> None:
    results = {r.name: r for r in cola.run(quick=True)}
    adapt = results["adapt_step_ms"]
    assert adapt.group == "cola" and adapt.unit == "ms"
    assert adapt.baseline is not None and adapt.baseline > 0 and "forward" in (adapt.baseline_name or "")
    assert math.isfinite(adapt.value) and adapt.value > 0
    assert results["adapt_step_ms_p99"].value >= adapt.value
    assert "adapt_step_numerla_ms" in results and "act_mean_ms" in results
