"""``iris-emulator``: serve six virtual GO-M8010-6 motors on a pty (and optionally a loopback socket).

    iris-emulator --link /tmp/iris-bus              # then open /tmp/iris-bus with GoM8010Bus
    iris-emulator --link /tmp/iris-bus --plant independent --socket 5555 --fault-rate 0.01

Prints one line when ready, serves until SIGINT/SIGTERM, prints one stats line (``iris-emulator stats {json}``: the
simulated time, the real-time factor, the physics overruns), then removes the symlink.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading

from lerobot_iris.motors.emulator import EmulatorConfig, MotorEmulator
from lerobot_iris.motors.realtime import keep_import_time_heap_out_of_gc

STATS_PREFIX = "iris-emulator stats "


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(","))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iris-emulator", description=__doc__.splitlines()[0])
    p.add_argument("--link", help="symlink to create at this path, pointing to the pty slave")
    p.add_argument("--no-pty", action="store_true", help="serve only on --socket")
    p.add_argument("--socket", type=int, metavar="PORT", help="also serve on socket://127.0.0.1:PORT (0 = any)")
    p.add_argument("--plant", choices=("arm", "independent"), default="arm")
    p.add_argument(
        "--ids",
        type=lambda s: tuple(int(x) for x in s.split(",")),
        default=(0, 1, 2, 3, 4, 5),
        help="comma-separated motor ids (default 0,1,2,3,4,5)",
    )
    p.add_argument("--initial-positions", type=_floats, help="joint positions, rad, comma-separated")
    p.add_argument("--encoder-offsets", type=_floats, help="power-up encoder offsets, rotor rad, comma-separated")
    p.add_argument("--temperature", type=float, default=35.0, help="motor temperature, °C")
    p.add_argument("--reply-delay", type=float, default=0.0, help="seconds before each reply")
    p.add_argument("--torque-limit", type=float, default=23.7, help="output-side torque clamp, N·m")
    p.add_argument("--brake-damping", type=float, default=0.0, help="status-0 short-circuit damping, N·m·s/rad")
    p.add_argument("--crc-init", type=lambda s: int(s, 0), default=0, help="CRC init (0x2CBB for Go2 motors)")
    p.add_argument("--echo", action="store_true", help="echo every command before its reply")
    p.add_argument("--fault-rate", type=float, default=0.0, help="probability of a random fault per reply")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING,
        stream=sys.stderr,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    if args.no_pty and args.socket is None:
        print("iris-emulator: --no-pty needs --socket PORT", file=sys.stderr)
        return 2
    config = EmulatorConfig(
        motor_ids=args.ids,
        plant=args.plant,
        initial_positions=args.initial_positions,
        encoder_offsets=args.encoder_offsets,
        temperatures=args.temperature,
        reply_delay_s=args.reply_delay,
        torque_limit=args.torque_limit,
        brake_damping=args.brake_damping,
        crc_init=args.crc_init,
        echo=args.echo,
        fault_rate=args.fault_rate,
        seed=args.seed,
        pty=not args.no_pty,
        link=args.link,
        socket_port=args.socket,
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    keep_import_time_heap_out_of_gc()  # else a full collection stalls every reply for ~250 ms
    with MotorEmulator(config) as emu:
        where = []
        if emu.pty_name is not None:
            where.append(f"{emu.port} (pty {emu.pty_name})" if args.link else emu.pty_name)
        if emu.socket_url is not None:
            where.append(emu.socket_url)
        print(f"iris-emulator ready on {', '.join(where)}, {len(emu.motors)} motors, plant={args.plant}", flush=True)
        while not stop.wait(0.5):
            if emu.error is not None:
                print(f"iris-emulator: server thread failed: {emu.error!r}", file=sys.stderr)
                return 1
        # One line a caller can parse: how faithfully the plant kept to the wall clock the driver commands by.
        stats = {
            "sim_time_s": emu.sim_time,
            "real_time_factor": emu.real_time_factor(),
            "physics_overruns": emu.physics_overruns,
        }
        print(f"{STATS_PREFIX}{json.dumps(stats)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
