"""``synergy robot-emulator``: run the MuJoCo robot emulator as a bridge driver on a loopback port."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from pipeline.errors import ConfigError
from pipeline.resources import DEFAULT_ROBOT

DEFAULT_PORT = 47800


def add_commands(subparsers: Any) -> None:
    """Add ``robot-emulator`` to the ``synergy`` sub-command parsers."""
    p = subparsers.add_parser("robot-emulator", help="run a MuJoCo robot that speaks the bridge protocol")
    p.add_argument("--robot", default=DEFAULT_ROBOT)
    p.add_argument("--host", default="127.0.0.1", help="loopback address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"UDP port (default {DEFAULT_PORT})")
    p.add_argument("--token", default=None, help="shared token (default: $SYNERGY_BRIDGE_TOKEN)")
    p.add_argument("--rate", type=float, default=1000.0, help="physics rate [Hz] (default 1000)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print one machine-readable summary")
    p.set_defaults(func=cmd_robot_emulator)


def cmd_robot_emulator(args: argparse.Namespace) -> int:
    from pipeline.bridge.emulator import EmulatorConfig, RobotEmulator
    from pipeline.robot import load_robot

    token = args.token if args.token is not None else os.environ.get("SYNERGY_BRIDGE_TOKEN", "")
    if not args.rate > 0:
        raise ConfigError(f"--rate must be > 0 Hz, got {args.rate}")
    emulator = RobotEmulator(load_robot(args.robot), token, args.host, args.port,
                             EmulatorConfig(timestep=1.0 / args.rate))
    host, port = emulator.address
    if not args.json:
        print(f"robot emulator ({args.robot}) listening on udp://{host}:{port}; Ctrl-C stops", file=sys.stderr)
    interrupted = False
    try:
        emulator.serve(max_seconds=args.duration)
    except KeyboardInterrupt:
        interrupted = True
    stats: dict[str, Any] = emulator.stats.as_dict()
    if args.json:
        print(json.dumps({"ok": True, "robot": args.robot, "host": host, "port": port,
                          "interrupted": interrupted, "stats": stats}, indent=2))
    else:
        print(", ".join(f"{k} {v}" for k, v in stats.items()))
    return 0
