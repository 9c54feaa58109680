"""Real-time process set-up: the import-time heap out of the garbage collector's walks."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

PROBE = textwrap.dedent(
    """
    import gc, json, time
    import lerobot_iris.robots.iris.control_process  # what the control loop's process imports (LeRobot, torch)
    from lerobot_iris.motors.realtime import keep_import_time_heap_out_of_gc

    def full_collection_s():
        best = float("inf")
        for _ in range(3):  # the least of three: a loaded machine only ever adds time
            t = time.perf_counter()
            gc.collect()
            best = min(best, time.perf_counter() - t)
        return best

    before = full_collection_s()
    frozen = keep_import_time_heap_out_of_gc()
    print(json.dumps({"before_s": before, "after_s": full_collection_s(), "frozen": frozen}))
    """
)


def test_a_full_collection_no_longer_walks_the_import_time_heap():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    print(result)
    assert result["frozen"] > 100_000
    # Side by side in one process: the same collection, before and after (measured here: 0.22 s -> 0.001 ms).
    assert result["after_s"] < result["before_s"] / 20, result
