"""``namo-bench``: experiments and benchmarks (design section 8).

``namo-bench perf|collect|regression|action|sr-bias|blockage|overall|calibration|legs|all
[--trials N] [--workers N] [--out DIR] [--seed N]``; the experiments also take ``--strategies``,
``--scenarios``, ``--estimator-config`` and ``--backend local|ray [--ray-address ADDR]``;
``calibration`` takes ``--strategy`` and ``--scenarios``; ``legs --from DIR[,DIR]`` fits the
legs of ``namounc_expected`` on the missions of earlier runs (:mod:`namo_bt.bench.legs`);
``soak --missions N [--no-record]`` runs N consecutive lockstep missions on one robot process and samples both
processes' memory and descriptors (:mod:`namo_bt.bench.soak`).
"""

from __future__ import annotations

import argparse
import sys

from namo_bt.bench.worker import limit_malloc_arenas, one_blas_thread

# subcommand -> the issue that implements it
PENDING: dict[str, int] = {}
EXPERIMENTS = ("action", "sr-bias", "blockage", "overall", "all")
COMMANDS = ("perf", "collect", "regression", "action", "sr-bias", "blockage", "overall", "calibration", "legs",
            "soak", "all")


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
        help="missions per cell (default: the protocol's, 20 a cell in the ablations, 12 a warehouse "
        "configuration and 70 in the room in the overall comparison); for perf, timed calls per "
        "measure (default: per measure)",
    )
    parser.add_argument("--drives", choices=("bypass", "loaded"), default="bypass",
                        help="collect only: bypass (the GLR model's drives, default) or loaded (paired "
                             "loaded and unloaded drives: namo_bt/models/drive_model.json; --seed >= 1000, "
                             "--trials pairs, default 40)")
    parser.add_argument("--workers", type=_positive_int, default=1, help="parallel robot processes (default 1)")
    parser.add_argument("--out", default=None, help="output directory (default results/<command>)")
    parser.add_argument("--seed", type=_non_negative_int, default=0, help="base seed (default 0)")
    parser.add_argument(
        "--sections",
        default=None,
        help="perf only: comma-separated sections to run (default: all but mission, the "
             "end-to-end mission set: --sections mission)",
    )
    parser.add_argument("--strategies", default=None,
                        help="experiments only: comma-separated strategies to run (default: the experiment's)")
    parser.add_argument("--from", dest="from_dirs", default=None,
                        help="legs: comma-separated folders of earlier runs (calibration or experiment "
                        "--out) whose missions' legs are fitted; collect --drives loaded: the folder of "
                        "an earlier run of the same seeds, whose drive_pairs.csv is estimated again")
    parser.add_argument("--strategy", default=None,
                        help="calibration only: the strategy whose first decisions are calibrated (default namounc)")
    parser.add_argument("--estimator-config", default=None,
                        help="experiments only: estimators.yaml for every mission (default configs/estimators.yaml)")
    parser.add_argument("--scenarios", default=None,
                        help="experiments: comma-separated scenarios of the grid to run (default: all of them); "
                        "calibration: scenario names or scenario files")
    parser.add_argument("--missions", type=_positive_int, default=200,
                        help="soak only: consecutive lockstep missions on one robot process (default 200)")
    parser.add_argument("--no-record", action="store_true",
                        help="soak only: no mission.mcap in the missions' run directories (as namo-mission "
                        "--no-record), to tell the bag writer's share of the memory")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="experiments only: where the missions run: local processes (default) or Ray tasks "
                        "(pip install -e '.[cluster]')")
    parser.add_argument("--ray-address", default=None,
                        help="with --backend ray: a running Ray cluster (auto, or ray://host:port); default: start "
                        "a local Ray instance of --workers CPUs on 127.0.0.1")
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


def run_collect_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench collect``: drive the simulated robot, write ``data/bypass_*.csv`` and the
    shipped GLR model (see :mod:`namo_bt.bench.collect`)."""
    from pathlib import Path

    from namo_bt.bench.collect import run_collect

    if args.drives == "loaded":  # the loaded slowdown and back-out spread, beside the GLR model
        from namo_bt.bench.collect_loaded import MIN_SEED, run_collect_loaded

        if args.seed < MIN_SEED:
            parser.print_usage(sys.stderr)
            print(f"namo-bench: error: --seed: {args.seed}: collect --drives loaded uses seeds >= {MIN_SEED} "
                  "(the protocol's are 0-69)", file=sys.stderr)
            return 2
        n = 40 if args.trials is None else args.trials
        command = f"namo-bench collect --drives loaded --seed {args.seed} --trials {n}"
        reuse = Path(args.from_dirs) if args.from_dirs else None  # re-estimate an earlier run's pairs
        run_collect_loaded(Path(args.out or "data"), list(range(args.seed, args.seed + n)), command, reuse=reuse)
        return 0
    legs = 50
    train = 1500 if args.trials is None else args.trials
    run_collect(Path(args.out or "data"), train=train, test=max(legs, (train * 2) // 5), legs=legs,
                workers=args.workers, seed=args.seed)
    return 0


def run_regression_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench regression``: the paper's bypass-time regression experiment."""
    from pathlib import Path

    from namo_bt.bench.regression import run_regression

    out = Path(args.out or "results/regression")
    summary = run_regression(out)
    print((out / "summary.md").read_text())
    print(f"namo-bench regression: wrote {out}/summary.json, summary.md, regression_abs_error.png "
          f"({summary['n_train']} training and {summary['n_test']} test drives)")
    return 0


# subcommand -> handler(args, parser) -> exit code; a subcommand moves here from PENDING when
# its issue lands
def run_experiment_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench action|sr-bias|blockage|overall|all``: see :mod:`namo_bt.bench.experiments`."""
    from pathlib import Path

    from namo_bt.bench.experiments import run_experiment

    out = Path(args.out or ("results" if args.command == "all" else f"results/{args.command}"))
    scenarios = None
    if args.scenarios is not None:
        from namo_bt.bench.experiments import experiment_scenarios

        grid = experiment_scenarios(args.command)
        scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
        unknown = [s for s in scenarios if s not in grid]
        if unknown or not scenarios:
            parser.print_usage(sys.stderr)
            print(f"namo-bench: error: --scenarios: not in the grid of {args.command}: {unknown}; "
                  f"its scenarios: {grid}", file=sys.stderr)
            return 2
    if args.backend == "ray":
        from namo_bt.bench.ray_backend import RayMissing, import_ray

        try:
            import_ray(args.ray_address)
        except RayMissing as e:
            print(f"namo-bench: error: {e}", file=sys.stderr)
            return 2
    if args.command == "all":  # the regression first: seconds, from the committed drives
        from namo_bt.bench.regression import run_regression

        summary = run_regression(out / "regression")
        print(f"namo-bench all: regression GLR median abs. error {summary['glr']['median_abs_error']:.2f} s "
              f"-> {out / 'regression'}", flush=True)
    strategies = None
    if args.strategies is not None:
        from namo_bt.mission import STRATEGIES

        strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
        unknown = [s for s in strategies if s not in STRATEGIES]
        if unknown or not strategies:
            parser.print_usage(sys.stderr)
            print(f"namo-bench: error: --strategies: unknown {unknown}; known: {sorted(STRATEGIES)}", file=sys.stderr)
            return 2
    if args.estimator_config is not None:
        from namo_bt.config import ConfigError, load_estimator_config

        try:
            load_estimator_config(args.estimator_config)
        except ConfigError as e:
            print(f"namo-bench: error: {e}", file=sys.stderr)
            return 2
    from namo_bt.bench.experiments import MissionsLost
    from namo_bt.bench.ray_backend import RayUnreachable

    try:
        run_experiment(args.command, out, trials=args.trials, workers=args.workers, seed=args.seed,
                       strategies=strategies, estimator_config=args.estimator_config, scenarios=scenarios,
                       backend=args.backend, ray_address=args.ray_address)
    except RayUnreachable as e:
        print(f"namo-bench: error: {e}", file=sys.stderr)
        return 3
    except MissionsLost as e:
        print((out / "summary.md").read_text())
        print(f"namo-bench: {e}; run the same command again to resume them", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # the workers (and a local Ray instance) are stopped by now
        print(f"namo-bench: interrupted; {out / 'results.csv'} keeps the missions that ended; the same "
              "command resumes", file=sys.stderr)
        return 130
    print((out / "summary.md").read_text())
    return 0


def run_calibration_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench calibration``: see :mod:`namo_bt.bench.calibration`."""
    import json
    from pathlib import Path

    from namo_bt.bench.calibration import run_calibration
    from namo_bt.bench.experiments import ALL_BLOCKED, WAREHOUSE
    from namo_bt.config import ConfigError
    from namo_bt.mission import STRATEGIES
    from namo_bt.world.scenario import load_scenario

    strategy = args.strategy or "namounc"
    if strategy not in STRATEGIES:
        parser.print_usage(sys.stderr)
        print(f"namo-bench: error: --strategy: unknown {strategy!r}; known: {sorted(STRATEGIES)}", file=sys.stderr)
        return 2
    scenarios = WAREHOUSE + ALL_BLOCKED  # the overall comparison's draws
    if args.scenarios is not None:
        scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
        if not scenarios:
            parser.print_usage(sys.stderr)
            print("namo-bench: error: --scenarios: empty", file=sys.stderr)
            return 2
        for name in scenarios:
            try:
                load_scenario(name)
            except ConfigError as e:
                print(f"namo-bench: error: --scenarios: {e}", file=sys.stderr)
                return 2
    out = Path(args.out or "results/calibration")
    summary = run_calibration(out, trials=args.trials or 12, workers=args.workers, seed=args.seed,
                              estimator_config=args.estimator_config, scenarios=scenarios, strategy=strategy)
    print(json.dumps(summary, indent=2))
    return 0


def run_legs_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench legs``: see :mod:`namo_bt.bench.legs`."""
    import json
    from pathlib import Path

    from namo_bt.bench.legs import run_legs
    from namo_bt.config import ConfigError

    folders = [Path(f.strip()) for f in (args.from_dirs or "").split(",") if f.strip()]
    missing = [str(f) for f in folders if not f.is_dir()]
    if not folders or missing:
        parser.print_usage(sys.stderr)
        print(f"namo-bench: error: --from: needs existing folders of earlier runs; not found: {missing}",
              file=sys.stderr)
        return 2
    try:
        summary = run_legs(folders, Path(args.out or "results/legs"), args.estimator_config)
    except ConfigError as e:
        print(f"namo-bench: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary["legs"], indent=2))
    return 0


def run_soak_command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``namo-bench soak``: see :mod:`namo_bt.bench.soak`."""
    from namo_bt.bench.soak import main_soak

    return main_soak(args.out, args.missions, record=not args.no_record)


HANDLERS = {"perf": run_perf_command, "soak": run_soak_command, "legs": run_legs_command, "collect": run_collect_command,
            "regression": run_regression_command, "calibration": run_calibration_command,
            **{name: run_experiment_command for name in EXPERIMENTS}}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    limit_malloc_arenas()  # before any thread: the soak's missions run in this process
    one_blas_thread()
    if args.command not in EXPERIMENTS:
        for flag, given in (("--backend ray", args.backend == "ray"), ("--ray-address", args.ray_address),
                            ("--scenarios", args.scenarios if args.command != "calibration" else None)):
            if given:
                parser.print_usage(sys.stderr)
                print(f"namo-bench: error: {flag}: for the experiments only ({'|'.join(EXPERIMENTS)}); "
                      f"{args.command} runs locally", file=sys.stderr)
                return 2
    if args.strategy is not None and args.command != "calibration":
        parser.print_usage(sys.stderr)
        print("namo-bench: error: --strategy: for calibration only (the experiments take --strategies)",
              file=sys.stderr)
        return 2
    if args.ray_address is not None and args.backend != "ray":
        parser.print_usage(sys.stderr)
        print("namo-bench: error: --ray-address: needs --backend ray", file=sys.stderr)
        return 2
    handler = HANDLERS.get(args.command)
    if handler is None:
        issue = PENDING.get(args.command, "?")
        print(f"namo-bench: subcommand {args.command} arrives with issue {issue}", file=sys.stderr)
        return 2
    return handler(args, parser)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
