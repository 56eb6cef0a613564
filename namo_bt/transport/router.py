"""A Zenoh router in a Python session, for deployments across hosts (no extra binary).

    python -m namo_bt.transport.router --listen tcp/0.0.0.0:7447 [--zenoh-config FILE]

The robot process and the executive both connect to it (``namo-sim --connect``,
``namo-mission --connect``); see ``docs/operations.md``. Prints one line when ready and runs
until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from namo_bt.transport import protocol as P


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m namo_bt.transport.router", description=__doc__.splitlines()[0])
    ap.add_argument("--listen", action="append", default=None, help="endpoint(s) to listen on "
                    "(default tcp/127.0.0.1:7447; tcp/0.0.0.0:7447 for other hosts)")
    ap.add_argument("--zenoh-config", default=None, metavar="FILE",
                    help="Zenoh JSON5 file (TLS, credentials, access control)")
    args = ap.parse_args(argv)
    import zenoh

    listen = args.listen or [P.DEFAULT_LISTEN]
    try:
        session = zenoh.open(P.zenoh_session_config(P.zenoh_config(listen=listen, mode="router"),
                                                    args.zenoh_config))
    except (ValueError, zenoh.ZError) as exc:  # a bad file; a listener that cannot bind
        print(f"namo-router: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"namo-router ready: listen={','.join(listen)}", flush=True)
    stop.wait()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
