"""Benchmark: six-motor command/feedback cycles through the pty emulator, free-running and paced at 200 Hz.

The emulator runs in its own process (``python -m lerobot_iris.scripts.emulator``) so it does not share the GIL
with the driver. Reported: cycles/s, p50/p99/max cycle time, and the driver's own CPU time per cycle
(``time.thread_time`` around ``command_all``: user + system time of the calling thread, which excludes the time
spent blocked waiting for replies). Targets from the motors issue: p99 < 5 ms at 200 Hz, driver CPU < 1 ms/cycle.

    python benchmarks/bench_motors.py --cycles 5000 --paced-seconds 10 --out bench_motors.json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import platform
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lerobot_iris.motors import MotorCommand  # noqa: E402
from lerobot_iris.motors.bus import GoM8010Bus  # noqa: E402

IRIS_KP = (8.0, 8.0, 8.0, 6.0, 6.0, 6.0)  # rotor gains of the reference node (iris_facts §3), ×6.33² at the output
IRIS_KD = (0.03, 0.15, 0.06, 0.05, 0.03, 0.03)
R2 = 6.33**2


def _percentile(xs: list[float], p: float) -> float:
    s = sorted(xs)
    return s[max(0, math.ceil(p * len(s)) - 1)]


def _summary(cycle_s: list[float], cpu_s: list[float], wall_s: float) -> dict[str, float]:
    return {
        "cycles": len(cycle_s),
        "cycles_per_s": len(cycle_s) / wall_s,
        "p50_ms": _percentile(cycle_s, 0.50) * 1e3,
        "p99_ms": _percentile(cycle_s, 0.99) * 1e3,
        "max_ms": max(cycle_s) * 1e3,
        "driver_cpu_ms_per_cycle": sum(cpu_s) / len(cpu_s) * 1e3,
    }


def _commands(t: float) -> list[MotorCommand]:
    q = 0.2 * math.sin(t)
    return [MotorCommand(i, q=q, kp=IRIS_KP[i] * R2, kd=IRIS_KD[i] * R2) for i in range(6)]


def run_cycles(bus: GoM8010Bus, n: int, period_s: float | None) -> tuple[dict[str, float], int]:
    cycle_s: list[float] = []
    cpu_s: list[float] = []
    failures = 0
    perf, thread_time = time.perf_counter, time.thread_time
    start = next_t = perf()
    for k in range(n):
        cmds = _commands(k * 0.005)
        c0, t0 = thread_time(), perf()
        results = bus.command_all(cmds)
        t1, c1 = perf(), thread_time()
        cycle_s.append(t1 - t0)
        cpu_s.append(c1 - c0)
        failures += sum(not r.ok for r in results)
        if period_s is not None:
            next_t += period_s
            slack = next_t - perf()
            if slack > 0:
                time.sleep(slack)
    return _summary(cycle_s, cpu_s, perf() - start), failures


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=5000, help="free-running six-motor cycles")
    ap.add_argument("--paced-seconds", type=float, default=10.0, help="duration of the 200 Hz paced run")
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--plant", default="independent", choices=("independent", "arm"))
    ap.add_argument("--out", type=Path, help="write the results as JSON here")
    args = ap.parse_args()

    link = Path(tempfile.mkdtemp(prefix="iris-bench-")) / "bus"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    emu = subprocess.Popen(
        [sys.executable, "-m", "lerobot_iris.scripts.emulator", "--link", str(link), "--plant", args.plant],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        if not select.select([emu.stdout], [], [], 60)[0]:
            raise RuntimeError("emulator did not become ready within 60 s")
        ready = emu.stdout.readline().strip()
        with GoM8010Bus(str(link)) as bus:
            run_cycles(bus, 200, None)  # warm-up: caches, branch predictors, the emulator's first frames
            bus.reset_stats()
            free, free_fail = run_cycles(bus, args.cycles, None)
            free["transaction_p99_ms"] = bus.latency().p99 * 1e3
            paced, paced_fail = run_cycles(bus, int(args.paced_seconds * args.rate), 1.0 / args.rate)
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.wait(timeout=30)
        with contextlib.suppress(OSError):
            link.parent.rmdir()  # the emulator removed the symlink itself
    paced_key = f"paced_{int(args.rate)}hz"
    result = {
        "emulator": ready,
        "python": sys.version.split()[0],
        "machine": f"{platform.machine()} {os.cpu_count()} cpu",
        "free_running": {**free, "failed_transactions": free_fail},
        paced_key: {**paced, "failed_transactions": paced_fail, "target_hz": args.rate},
    }
    rows = [("free-running", result["free_running"]), (f"paced {args.rate:.0f} Hz", result[paced_key])]
    print(
        f"{'run':<14} {'cycles':>7} {'cycles/s':>9} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'cpu ms/cyc':>10} "
        f"{'failed':>6}"
    )
    for name, r in rows:
        print(
            f"{name:<14} {r['cycles']:>7d} {r['cycles_per_s']:>9.1f} {r['p50_ms']:>7.3f} {r['p99_ms']:>7.3f} "
            f"{r['max_ms']:>7.3f} {r['driver_cpu_ms_per_cycle']:>10.3f} {r['failed_transactions']:>6d}"
        )
    if args.out:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
