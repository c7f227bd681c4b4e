"""The collector paused for a bulk job, and a one-shot process's frozen survivors."""

from __future__ import annotations

import gc
import subprocess
import sys

from numerla_dsl import gc_pause


def test_paused_turns_the_collector_off_and_back_on() -> None:
    assert gc.isenabled()
    with gc_pause.paused():
        assert not gc.isenabled()
        with gc_pause.paused():  # nested: the outer block re-enables it
            assert not gc.isenabled()
        assert not gc.isenabled()
    assert gc.isenabled()


def test_by_default_nothing_is_frozen() -> None:
    before = gc.get_freeze_count()
    with gc_pause.paused():
        kept = [object() for _ in range(100)]
    assert gc.get_freeze_count() == before and kept


def test_a_one_shot_process_freezes_what_a_job_leaves_alive() -> None:
    # in a child: freezing is for the whole process, and the test process must not be frozen
    code = (
        "import gc\n"
        "from numerla_dsl import gc_pause\n"
        "gc_pause.one_shot()\n"
        "with gc_pause.paused():\n"
        "    kept = [[i] for i in range(1000)]\n"
        "assert gc.isenabled()\n"
        "assert gc.get_freeze_count() >= 1000, gc.get_freeze_count()\n"
        "assert not any(o is kept for o in gc.get_objects())\n"  # out of every generation's scan
    )
    subprocess.run([sys.executable, "-c", code], check=True)
