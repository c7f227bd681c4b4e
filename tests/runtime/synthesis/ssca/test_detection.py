from __future__ import annotations

import pytest

from runtime.synthesis.ssca.detection import NoveltyDetector

MODE = {"d_car": 30.0, "v_car": 5.0, "d_ped": 9.0, "v_ped": 5.0, "light": "red"}


def test_novel_after_w_consecutive_out_of_space_steps_and_samples_kept():
    det = NoveltyDetector(window=3)
    assert not det.observe(MODE, out_of_space=True)
    assert not det.observe(MODE, out_of_space=True)
    assert det.observe(MODE, out_of_space=True)  # the third consecutive report
    assert det.detections == 1
    assert len(det.samples) == 3  # the window's samples are kept too
    det.observe(MODE, out_of_space=True)
    assert len(det.samples) == 4


def test_a_stray_report_is_not_novelty():
    det = NoveltyDetector(window=3)
    for _ in range(10):
        det.observe(MODE, out_of_space=True)
        det.observe(MODE, out_of_space=False)
    assert not det.novel and det.detections == 0 and det.samples == []
    assert len(det.known) == 10


def test_novelty_ends_after_w_clean_steps_or_at_episode_end():
    det = NoveltyDetector(window=2)
    for _ in range(2):
        det.observe(MODE, out_of_space=True)
    assert det.novel
    assert det.observe(MODE, out_of_space=False)  # one clean step: still novel
    assert not det.observe(MODE, out_of_space=False)
    for _ in range(2):
        det.observe(MODE, out_of_space=True)
    det.end_episode()
    assert not det.novel and len(det.samples) == 4


def test_surprise_score_triggers_only_above_threshold():
    det = NoveltyDetector(window=2, surprise_threshold=0.9)
    det.observe(MODE, out_of_space=False, surprise=0.95)
    det.observe(MODE, out_of_space=False, surprise=0.5)
    assert not det.novel
    det.observe(MODE, out_of_space=False, surprise=0.95)
    assert det.observe(MODE, out_of_space=False, surprise=0.99)
    assert det.samples[0].reason.startswith("surprise")


def test_snapshot_callable_only_runs_on_flagged_steps():
    calls = []
    det = NoveltyDetector(window=1)
    det.observe(MODE, out_of_space=False, snapshot=lambda: calls.append(1))
    det.observe(MODE, out_of_space=True, snapshot=lambda: calls.append(2) or "snap")
    assert calls == [2] and det.samples[0].snapshot == "snap"


def test_known_reservoir_is_bounded():
    det = NoveltyDetector(window=1, max_known=5)
    for i in range(100):
        det.observe({**MODE, "d_car": float(i)}, out_of_space=False)
    assert len(det.known) == 5
    assert len({m["d_car"] for m in det.known}) == 5


def test_window_must_be_positive():
    with pytest.raises(ValueError):
        NoveltyDetector(window=0)
