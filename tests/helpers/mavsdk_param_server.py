"""A real MAVLink parameter server for the upload tests: MAVSDK's ParamServer as an autopilot.

Run ``python tests/helpers/mavsdk_param_server.py PORT [--omit NAME] [--as-int NAME]
[--value NAME=V] [--extra N]``.
It provides the default parameter map's 18 names plus a few unrelated ones *before* connecting
(MAVSDK requires that), listens on ``udpin://127.0.0.1:PORT``, prints ``READY`` and then serves
commands on stdin, one a line:

- ``dump``: print the server's own view of every parameter as one JSON line;
- ``quit`` (or end of stdin): exit.

MAVSDK's log goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys

#: The default map's names and starting values (REAL32 unless listed in INT_PARAMS).
DEFAULT_PARAMS: dict[str, float | int] = {
    "TRJ_K_F": 1.0,
    "TRJ_K_Z": 1.0,
    "TRJ_A_F": 1.0,
    "TRJ_A_Z": 1.0,
    "TRJ_A_V": 1.0,
    "TRJ_K_ROLL": 4.0,
    "TRJ_K_PITCH": 4.0,
    "TRJ_K_YAW": 4.0,
    "TRJ_A_ROLL": 4.0,
    "TRJ_A_PITCH": 4.0,
    "TRJ_A_YAW": 4.0,
    "TRJ_TRIM_X": 0.0,
    "TRJ_TRIM_Y": 0.0,
    "TRJ_TRIM_Z": 0.0,
    "TRJ_Z_REF": 1.0,
    "TRJ_V_REF": 0.5,
    "MPC_THR_HOVER": 0.5,
    "TRJ_DIR": -1,
    # unrelated parameters a real vehicle also has
    "SYS_AUTOSTART": 4001,
    "MC_ROLL_P": 6.5,
    "COM_ARM_WO_GPS": 1,
}
INT_PARAMS = {"TRJ_DIR", "SYS_AUTOSTART", "COM_ARM_WO_GPS"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("port", type=int)
    ap.add_argument("--omit", action="append", default=[], help="leave this name out")
    ap.add_argument("--as-int", action="append", default=[], help="provide this name as INT32")
    ap.add_argument("--value", action="append", default=[], help="NAME=VALUE start value")
    ap.add_argument("--extra", type=int, default=0, help="add this many REAL32s X_PARAM_0000...")
    args = ap.parse_args(argv)

    from mavsdk import ComponentType, Configuration, LogLevel, Mavsdk, log_subscribe
    from mavsdk.plugins.param_server import ParamServer

    def to_stderr(level: LogLevel, message: str, _file: str | None, _line: int) -> bool:
        if level >= LogLevel.WARN:
            print(f"[mavsdk {level.name}] {message}", file=sys.stderr, flush=True)
        return True

    log_subscribe(to_stderr)
    params = dict(DEFAULT_PARAMS)
    ints = set(INT_PARAMS) | set(args.as_int)
    for item in args.value:
        name, _, v = item.partition("=")
        params[name] = float(v)
    for name in args.omit:
        params.pop(name, None)
    for i in range(args.extra):  # a list as long as PX4's (about 900)
        params[f"X_PARAM_{i:04d}"] = i / 8

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    server = ParamServer(mavsdk.server_component())
    for name, value in params.items():
        if name in ints:
            server.provide_param_int(name, int(value))
        else:
            server.provide_param_float(name, float(value))
    result = mavsdk.add_any_connection(f"udpin://127.0.0.1:{args.port}")
    print(f"READY {result}", flush=True)

    for line in sys.stdin:
        cmd = line.strip()
        if cmd == "dump":
            everything = server.retrieve_all_params()
            out: dict[str, float | int] = {p.name: p.value for p in everything.float_params}
            out.update({p.name: p.value for p in everything.int_params})
            print(json.dumps(out), flush=True)
        elif cmd == "quit":
            break
    server.destroy()
    mavsdk.destroy()
    return 0


if __name__ == "__main__":
    sys.exit(main())
