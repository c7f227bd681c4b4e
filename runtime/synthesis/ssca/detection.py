"""Novel-mode detection: when the shipped rules stop describing the world.

A step is *flagged* when the monitor reports the mode out of the declared mode space (rule 1 of the
language contract), or when the belief's "no known mode explains this" score is above a threshold.
The mode becomes *novel* once W consecutive steps are flagged, and stops being novel after W
consecutive unflagged steps (the same window, so one stray reading neither starts nor ends it).

While novel the agent drives under the fallback (`NoveltyDetector.novel` tells it to), and the
detector keeps the flagged samples (with an optional simulator snapshot each) for guard and
allowed-set synthesis, and a bounded reservoir of unflagged ones as the known partitions' samples.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class NovelSample:
    mode: dict[str, Any]
    step: int
    episode: int
    snapshot: Any = None  # a copy of the simulator in this state, for lookahead rollouts
    reason: str | None = None


@dataclass
class NoveltyDetector:
    window: int = 5
    surprise_threshold: float | None = None  # None: out-of-space reports only
    max_known: int = 2000
    seed: int = 0
    # steps kept from *before* a novel mode showed (mode and snapshot), for tightening the old
    # partitions that led into it; 0 keeps none (and copies nothing)
    precursor_window: int = 0
    novel: bool = False
    samples: list[NovelSample] = field(default_factory=list)
    known: list[dict[str, Any]] = field(default_factory=list)
    detections: int = 0  # how many times the mode became novel
    precursors: list[NovelSample] = field(default_factory=list)
    flagged_by_surprise: int = 0  # flagged steps the surprise score flagged (alone or not)
    flagged_out_of_space: int = 0
    _flagged_run: int = 0
    _clear_run: int = 0
    _pending: deque = field(default_factory=deque)  # flagged samples before the window fills
    _recent: deque = field(default_factory=deque)  # the last unflagged steps (precursor_window)
    _episode: int = 0
    _step: int = 0
    _known_seen: int = 0

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window}")
        self._rng = np.random.default_rng(self.seed)

    def observe(
        self,
        mode: Mapping[str, Any],
        *,
        out_of_space: bool,
        surprise: float | None = None,
        snapshot: Any = None,
        reason: str | None = None,
        explained: bool = False,
    ) -> bool:
        """Record one step; returns whether the mode is novel after it (drive under the fallback).

        ``snapshot`` is kept with a flagged sample; pass a zero-argument callable to copy the
        simulator only on the steps that are flagged. ``explained``: a rule synthesised for an
        earlier novel mode decided this step, so that mode is known now and its surprise (the
        belief still lacks it) does not flag."""
        self._step += 1
        by_surprise = (
            not explained
            and self.surprise_threshold is not None
            and surprise is not None
            and float(surprise) > self.surprise_threshold
        )
        flagged = bool(out_of_space) or by_surprise
        self.flagged_by_surprise += int(by_surprise)
        self.flagged_out_of_space += int(bool(out_of_space))
        if flagged:
            why = reason or ("out of the mode space" if out_of_space else f"surprise {float(surprise):.3g}")
            snap = snapshot() if callable(snapshot) else snapshot  # copied only when it is kept
            sample = NovelSample(dict(mode), self._step, self._episode, snap, why)
            self._flagged_run += 1
            self._clear_run = 0
            if self.novel:
                self.samples.append(sample)
            else:
                self._pending.append(sample)
                if self._flagged_run >= self.window:
                    self.novel = True
                    self.detections += 1
                    self.samples.extend(self._pending)
                    self._pending.clear()
                    self.precursors.extend(self._recent)
                    self._recent.clear()
        else:
            self._flagged_run = 0
            self._pending.clear()
            self._remember_known(mode)
            if self.precursor_window > 0 and not self.novel:
                snap = snapshot() if callable(snapshot) else snapshot
                self._recent.append(NovelSample(dict(mode), self._step, self._episode, snap, "precursor"))
                while len(self._recent) > self.precursor_window:
                    self._recent.popleft()
            if self.novel:
                self._clear_run += 1
                if self._clear_run >= self.window:
                    self.novel = False
                    self._clear_run = 0
        return self.novel

    def end_episode(self) -> None:
        """A new episode starts from a known state; the samples are kept."""
        self._episode += 1
        self.novel = False
        self._flagged_run = self._clear_run = 0
        self._pending.clear()
        self._recent.clear()

    def _remember_known(self, mode: Mapping[str, Any]) -> None:
        """Reservoir sampling: a uniform sample of every unflagged mode seen, of bounded size."""
        self._known_seen += 1
        if len(self.known) < self.max_known:
            self.known.append(dict(mode))
        else:
            j = int(self._rng.integers(self._known_seen))
            if j < self.max_known:
                self.known[j] = dict(mode)
