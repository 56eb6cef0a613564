"""``python -m namo_bt.world``: write a world's map_server files, or print a mission."""

from __future__ import annotations

import argparse
import json
import sys

from namo_bt.config import ConfigError
from namo_bt.world.occupancy import write_world_map
from namo_bt.world.scenario import draw_mission


def main(argv: list[str] | None = None) -> int:
    """``python -m namo_bt.world WORLD OUT_STEM [--png]``: write the world's map_server files;
    ``python -m namo_bt.world --mission SCENARIO SEED``: print the mission as JSON."""
    ap = argparse.ArgumentParser(prog="python -m namo_bt.world")
    ap.add_argument("args", nargs="+", help="WORLD OUT_STEM, or with --mission: SCENARIO SEED")
    ap.add_argument("--png", action="store_true", help="write a PNG image instead of PGM")
    ap.add_argument("--mission", action="store_true")
    a = ap.parse_args(argv)
    if len(a.args) != 2:
        ap.error("expected two arguments")
    try:
        if a.mission:
            print(json.dumps(draw_mission(a.args[0], int(a.args[1])).to_dict(), indent=2))
        else:
            img, meta = write_world_map(a.args[0], a.args[1], "png" if a.png else "pgm")
            print(f"{img}\n{meta}")
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
