"""Process set-up for the processes that must keep real time: the 200 Hz control loop's and the motor emulator's.

Both import LeRobot and torch on the way (about 350,000 Python objects), and CPython's cyclic garbage collector now and
then walks every one of them: a full collection of that heap takes ~250 ms on a 2-core machine, with every thread of
the process stopped. For the control loop that is a 250 ms hole in the 200 Hz commands; for an emulator, 250 ms in
which no motor answers, so a driver with a 10-20 ms reply timeout sees every motor fail five times in a row and makes
the arm safe. Those objects live as long as the process, so after start-up they are moved out of the collector's reach
(``gc.freeze``); collections then walk only what the process made since, which takes well under a millisecond.
"""

from __future__ import annotations

import gc


def keep_import_time_heap_out_of_gc() -> int:
    """Freeze every object alive now out of the cyclic collector (they are still freed when unreferenced); returns
    how many objects the collector now skips. Call it once a process is set up, before its real-time work starts."""
    gc.freeze()
    return gc.get_freeze_count()
