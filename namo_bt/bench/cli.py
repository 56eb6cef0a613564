"""``namo-bench``: experiments and benchmarks (design section 8).

``namo-bench perf|collect|regression|action|sr-bias|blockage|overall|all [--trials N]
[--workers N] [--out DIR] [--seed N]``. This build implements ``perf``; the other subcommands
are recognised and exit 2 naming the issue that brings them, so scripts fail loudly rather than
silently producing nothing.
"""

from __future__ import annotations

import argparse
import sys

# subcommand -> the issue that implements it
PENDING = {
    "collect": 4,
    "regression": 4,
    "action": 6,
    "sr-bias": 6,
    "blockage": 6,
    "overall": 6,
    "all": 6,
}
COMMANDS = ("perf", "collect", "regression", "action", "sr-bias", "blockage", "overall", "all")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="namo-bench",
        description="NAMOUnc experiments and benchmarks; results go to --out "
        "(results.csv, summary.md, summary.json, PNG plots).",
    )
    parser.add_argument("command", choices=COMMANDS, help="what to run")
    parser.add_argument(
        "--trials",
        type=_positive_int,
        default=None,
        help="missions per cell; for perf, timed calls per measure (default: per measure)",
    )
    parser.add_argument("--workers", type=_positive_int, default=1, help="parallel robot processes (default 1)")
    parser.add_argument("--out", default=None, help="output directory (default results/<command>)")
    parser.add_argument("--seed", type=_non_negative_int, default=0, help="base seed (default 0)")
    parser.add_argument(
        "--sections",
        default=None,
        help="perf only: comma-separated sections to run (default: all of this build)",
    )
    return parser


def run_perf_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench perf``: see :mod:`namo_bt.bench.perf`."""
    from namo_bt.bench import perf

    out = args.out or "results/perf"
    sections = None if args.sections is None else [s.strip() for s in args.sections.split(",") if s.strip()]
    if sections is not None:
        unknown = [s for s in sections if s not in perf.SECTIONS]
        if unknown or not sections:
            parser.print_usage(sys.stderr)
            print(f"namo-bench: error: --sections: unknown {unknown}; known: {sorted(perf.SECTIONS)}", file=sys.stderr)
            return 2
    perf.run_perf(out, sections, trials=args.trials, seed=args.seed)
    return 0


# subcommand -> handler(args, parser) -> exit code; a subcommand moves here from PENDING when
# its issue lands
HANDLERS = {"perf": run_perf_command}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = HANDLERS.get(args.command)
    if handler is None:
        issue = PENDING.get(args.command, "?")
        print(f"namo-bench: subcommand {args.command} arrives with issue {issue}", file=sys.stderr)
        return 2
    return handler(args, parser)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
