"""The ``flexlaunch`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from training.algorithms import ALGORITHMS


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    from flexlaunch_env import __version__

    parser = argparse.ArgumentParser(prog="flexlaunch", description="Aeroelastic launcher model of Mooij & Gransden (2016).")
    parser.add_argument("--version", action="version", version=f"flexlaunch {__version__}")
    commands = parser.add_subparsers(dest="command")
    reproduce = commands.add_parser("reproduce", help="compare this model with the paper's numbers; write report, JSON, figures")
    reproduce.add_argument(
        "--out", type=Path, default=Path("results/reproduce"), help="output directory (default: results/reproduce)"
    )
    reproduce.add_argument("--json", type=Path, default=None, help="JSON file for the numbers (default: OUT/reproduce.json)")
    reproduce.add_argument("--vehicle", type=Path, default=None, help="vehicle TOML file (default: shipped PacAstro t = 63 s)")
    speed = commands.add_parser("speed", help="steps/s of FlexLaunch-v2 and its vector env against Pendulum-v1 and CartPole-v1")
    speed.add_argument("--json", type=Path, default=None, help="write the measurements to this JSON file")
    speed.add_argument("--steps", type=_positive_int, default=2000, help="single-env steps per round (default 2000)")
    speed.add_argument("--vector-steps", type=_positive_int, default=300, help="vector-env steps per round (default 300)")
    speed.add_argument(
        "--rounds", type=_positive_int, default=10, help="interleaved timing rounds; each case's best counts (default 10)"
    )
    bench = commands.add_parser("benchmark", help="PD, filtered PD, LQG and the shipped RL policy on the train and test splits")
    bench.add_argument(
        "--out", type=Path, default=Path("results/benchmark"), help="output directory (default: results/benchmark)"
    )
    bench.add_argument("--json", type=Path, default=None, help="JSON file (default: OUT/benchmark.json)")
    bench.add_argument("--episodes", type=int, default=None, help="seeded episodes per scenario (default 20, quick 3)")
    bench.add_argument("--quick", action="store_true", help="the paper's five figure cases, 3 episodes: a minute or two")
    bench.add_argument(
        "--split",
        choices=["train", "test", "all"],
        default="all",
        help="which split's cases (default: all; see docs/benchmark.md)",
    )
    bench.add_argument("--policy", type=Path, default=None, help="SB3 policy zip (default: the shipped policy)")
    bench.add_argument(
        "--rl-runs", type=Path, nargs="+", default=None, help="flexlaunch train run folders: one RL controller per seed"
    )
    bench.add_argument("--no-rl", action="store_true", help="leave the RL policy out")
    bench.add_argument("--rerun", type=Path, default=None, help="also record the paper's figure cases to this .rrd file")
    bench.add_argument("--rerun-cases", nargs="+", default=None, metavar="CASE", help="with --rerun: these cases instead")
    bench.add_argument(
        "--rerun-episodes", nargs="+", type=int, default=None, metavar="K", help="with --rerun: episodes (default 0)"
    )
    bench.add_argument("--ray-address", default=None, help="spread the cases over a Ray cluster (HOST:PORT or auto)")
    bench.add_argument("--workers", type=int, default=None, help="parallel tasks: more than 1 starts a local Ray (default 1)")

    view = commands.add_parser("view", help="record controllers on one scenario to rerun (.rrd file or a viewer)")
    view.add_argument("--preset", default="fig15", help="scenario preset (default fig15: gyro + sloshing, moderate)")
    view.add_argument("--controllers", nargs="+", default=["pd", "rl"], choices=["pd", "filtered_pd", "lqg", "rl", "rl_sac"])
    view.add_argument("--out", type=Path, default=Path("results/view.rrd"), help="recording file (default results/view.rrd)")
    view.add_argument("--spawn", action="store_true", help="open a rerun viewer instead of writing a file")
    view.add_argument("--seed", type=int, default=0)
    view.add_argument("--policy", type=Path, default=None, help="SB3 policy zip (default: the shipped policy)")

    mc = commands.add_parser(
        "montecarlo", help="one controller on N dispersed flights (Ray or in-process): success bound, load percentiles"
    )
    mc.add_argument(
        "--controller",
        nargs="+",
        choices=["pd", "filtered_pd", "lqg", "rl", "rl_sac"],
        help="one campaign each (required; one with --replay)",
    )
    mc.add_argument(
        "--samples", type=int, help="flights, each a dispersed model and its own seed (required, except with --replay)"
    )
    mc.add_argument("--preset", default=None, help="scenario preset (default: the env's defaults)")
    mc.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE", help="an env option (JSON value)")
    mc.add_argument("--seed", type=int, default=0, help="campaign seed: every flight's model and seed derive from it")
    mc.add_argument("--models", type=int, default=None, help="distinct dispersed models (default: samples, at most 1024)")
    mc.add_argument("--dispersion", type=float, default=1.0, help="scale of plant.DISPERSION_RANGES (default 1)")
    mc.add_argument("--horizon-s", type=float, default=60.0, help="flight length (default 60 s)")
    mc.add_argument("--chunk-flights", type=int, default=1024, help="flights per task, one vector-env batch (default 1024)")
    mc.add_argument("--confidence", type=float, default=0.9, help="confidence of the success lower bound (default 0.9)")
    mc.add_argument("--policy", type=Path, default=None, help="SB3 policy zip for --controller rl (default: the shipped one)")
    mc.add_argument(
        "--out", type=Path, default=None, help="output directory (default: results/montecarlo; OUT/CONTROLLER per campaign)"
    )
    mc.add_argument(
        "--json", type=Path, default=None, help="summaries JSON, controller -> summary (default: OUT/montecarlo.json)"
    )
    mc.add_argument("--ray-address", default=None, help="a Ray cluster (HOST:PORT or auto); default: a local Ray")
    mc.add_argument("--workers", type=int, default=None, help="parallel tasks (default: the CPUs; 1: in-process, no Ray)")
    mc.add_argument("--resume", action="store_true", help="continue the campaign in --out, keeping its finished chunks")
    mc.add_argument("--no-progress", action="store_true", help="no progress bar")
    mc.add_argument("--replay", type=int, default=None, metavar="FLIGHT", help="fly one flight of the campaign in --out again")
    mc.add_argument("--rerun", type=Path, default=None, help="with --replay: record the flight to this .rrd file")
    mc.add_argument(
        "--scaling", type=int, default=None, metavar="ROUNDS", help="measure 1 worker against --workers (default 2) Ray workers"
    )

    train = commands.add_parser("train", help="train an SB3 policy on the randomised scenario mixture")
    train.add_argument("--algo", choices=ALGORITHMS, required=True)
    train.add_argument("--config", type=Path, default=None, help="YAML config (default: the shipped training/configs/ALGO.yaml)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--seeds", default=None, help="several runs, e.g. 0-4 or 0,2,7: one Ray task each, into OUT/ALGO_seedN")
    train.add_argument(
        "--ray-address", default=None, help="with --seeds: a Ray cluster (HOST:PORT or auto); default: a local Ray"
    )
    train.add_argument("--workers", type=int, default=None, help="with --seeds: runs at once (default: the CPUs; 1: in-process)")
    train.add_argument("--timesteps", type=int, default=None, help="override the config's n_timesteps")
    train.add_argument("--out", type=Path, default=None, help="output directory (default: results/train/ALGO_seedN)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    return parser


def _benchmark(args: argparse.Namespace) -> int:
    from baselines.runner import run_benchmark_command

    _check_writable_dir(args.out, "--out")
    for path, what in ((args.json, "--json"), (args.rerun, "--rerun")):
        if path is not None:
            _check_output_file(path, what)

    return run_benchmark_command(
        args.out,
        args.json,
        args.episodes,
        args.quick,
        args.policy,
        not args.no_rl,
        args.rerun,
        args.split,
        args.rl_runs,
        args.workers,
        args.ray_address,
        args.rerun_cases,
        args.rerun_episodes,
    )


def _view(args: argparse.Namespace) -> int:
    from baselines.runner import controller_by_key
    from flexlaunch_env.sim.config import make_config
    from flexlaunch_env.tools.view import record_controllers

    make_config(args.preset)  # an unknown preset fails here, before a recording file is written
    if not args.spawn:
        _check_output_file(args.out, "--out")
    controllers = [controller_by_key(key, args.policy) for key in args.controllers]
    target = "a viewer" if args.spawn else str(args.out)
    print(f"recording {', '.join(c.name for c in controllers)} on preset {args.preset} -> {target}", flush=True)
    record_controllers(controllers, {"preset": args.preset}, None if args.spawn else args.out, args.spawn, args.seed)
    if not args.spawn:
        print(f"open it with: rerun {args.out}")
    return 0


def _train(args: argparse.Namespace) -> int:
    from training.train import parse_seeds, shipped_config, train, train_seeds

    if args.config is None:
        args.config = shipped_config(args.algo)

    if args.seeds is not None:
        seeds = parse_seeds(args.seeds)
        out = args.out if args.out is not None else Path("results/train")
        print(f"training {args.algo.upper()} seeds {seeds} from {args.config} -> {out}/{args.algo}_seedN", flush=True)
        runs = train_seeds(
            args.algo, args.config, seeds, out, args.timesteps, args.resume, args.workers, args.ray_address, not args.no_progress
        )
        for metadata in runs:
            print(f"seed {metadata['seed']}: done in {metadata['wall_time_s']:.0f} s")
        return 0
    if args.ray_address is not None or args.workers is not None:
        raise ValueError("--ray-address and --workers spread several runs: give --seeds")
    out = args.out if args.out is not None else Path("results/train") / f"{args.algo}_seed{args.seed}"
    print(f"training {args.algo.upper()} from {args.config} with seed {args.seed} -> {out}", flush=True)
    metadata = train(args.algo, args.config, args.seed, out, args.timesteps, progress=not args.no_progress, resume=args.resume)
    written = [out / name for name in ("final_model.zip", "best_model.zip", "learning_curve.png") if (out / name).is_file()]
    print(f"done in {metadata['wall_time_s']:.0f} s: " + ", ".join(str(path) for path in written))
    return 0


def _option(text: str) -> tuple[str, object]:
    import json

    key, separator, value = text.partition("=")
    if not separator or not key:
        raise ValueError(f"--set {text!r}: expected KEY=VALUE (a JSON value, or a bare string)")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def _montecarlo(args: argparse.Namespace) -> int:
    from baselines.campaign import check_ray_address, check_workers
    from baselines.montecarlo import Campaign, run_montecarlo_command

    out = args.out if args.out is not None else Path("results/montecarlo")
    controllers = args.controller or [None]
    if args.replay is not None:
        if len(controllers) != 1 or controllers[0] is None:
            raise ValueError("--replay flies one flight of one campaign: give one --controller")
        return _replay(out / controllers[0], args.replay, args.rerun)
    if args.rerun is not None:
        raise ValueError("--rerun records a replayed flight: give --replay FLIGHT")
    if len(set(controllers)) != len(controllers):
        raise ValueError(f"--controller names one twice: {controllers}")
    campaigns = [
        Campaign(
            controller=controller,
            samples=args.samples,
            preset=args.preset,
            seed=args.seed,
            dispersion=args.dispersion,
            models=args.models,
            horizon_s=args.horizon_s,
            options=dict(_option(text) for text in args.options),
            policy=None if args.policy is None else str(args.policy),
            chunk_flights=args.chunk_flights,
        )
        for controller in controllers
    ]
    check_workers(args.workers)
    check_ray_address(args.ray_address)
    _check_writable_dir(out, "--out")
    if args.json is not None:
        _check_output_file(args.json, "--json")
    if not 0.0 < args.confidence < 1.0:
        raise ValueError(f"--confidence must lie in (0, 1), got {args.confidence!r}")
    if args.scaling is not None:
        import json

        from baselines.montecarlo import measure_scaling

        if len(campaigns) != 1:
            raise ValueError("--scaling measures one controller's campaign: give one --controller")
        if args.ray_address is not None or args.resume:
            raise ValueError("--scaling measures a local Ray against this process: it takes no --ray-address or --resume")
        measured = measure_scaling(campaigns[0], args.scaling, args.workers or 2)
        print(f"ratio {measured['ratio_min']:.2f}-{measured['ratio_max']:.2f} over {args.scaling} rounds")
        if args.json is not None:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(measured, indent=2) + "\n")
        return 0
    command = " ".join(["flexlaunch", *sys.argv[1:]]) if sys.argv[1:2] == ["montecarlo"] else "flexlaunch montecarlo"
    summaries = run_montecarlo_command(
        campaigns, out, args.json, args.workers, args.ray_address, args.resume, args.confidence, not args.no_progress, command
    )
    for name, summary in summaries.items():
        worst = summary["worst_flights"][0]["flight"]
        print(
            f"replay {name}'s worst flight:"
            f" flexlaunch montecarlo --controller {name} --out {out} --replay {worst} --rerun flight.rrd"
        )
    return 0


def _replay(out: Path, flight: int, rerun_path: Path | None) -> int:
    import json

    from baselines.montecarlo import Campaign, replay_flight

    spec_path = out / "campaign.json"
    if not spec_path.is_file():
        raise ValueError(f"no campaign in {out} (no campaign.json): run flexlaunch montecarlo first")
    spec = json.loads(spec_path.read_text())
    spec.pop("fingerprint", None)
    campaign = Campaign(**spec)
    if rerun_path is not None:
        _check_output_file(rerun_path, "--rerun")
    outcome = replay_flight(campaign, flight, rerun_path)
    recorded = f"; recorded to {rerun_path} (open with: rerun {rerun_path})" if rerun_path else ""
    print(
        f"flight {flight} ({campaign.controller}): {outcome['termination']} at t = {outcome['time_s']:.2f} s,"
        f" theta = {outcome['theta_deg']:.2f} deg{recorded}"
    )
    return 0


def _check_output_file(path: Path, what: str) -> None:
    """A file that can be written (its folder writable or makeable, the path no folder)."""
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder; give a file name")
    _check_writable_dir(path.parent, f"{what}'s folder")


def _check_writable_dir(path: Path, what: str) -> None:
    """A folder that exists and can be written, or can be made: else a clear error before any work."""
    import os

    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{what} {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: {existing} is not writable")


def _speed(args: argparse.Namespace) -> int:
    from flexlaunch_env.tools.speed import format_speed, run_speed, write_speed_json

    if args.json is not None:
        _check_output_file(args.json, "--json")

    results = run_speed(steps=args.steps, vector_steps=args.vector_steps, rounds=args.rounds)
    print(format_speed(results))
    if args.json is not None:
        write_speed_json(results, args.json)
        print(f"wrote {args.json}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from flexlaunch_env.model.vehicle import load_vehicle
    from flexlaunch_env.tools.reproduce import run_reproduce

    start = time.perf_counter()
    print(f"[1/2] building models and comparing with the paper -> {args.out}", flush=True)
    result = run_reproduce(args.out, args.json, load_vehicle(args.vehicle))
    print(f"[2/2] wrote {args.out / 'report.md'}, figures and JSON in {time.perf_counter() - start:.1f} s", flush=True)
    stable = ", ".join(f"{case}: {'stable' if v['stable'] else 'UNSTABLE'}" for case, v in result.summary["headline"].items())
    print(f"      {len(result.rows)} numbers compared with the paper. PD 2.8/0.9 closed loop: {stable}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:  # no command: the help, not an error
        parser.print_help()
        return 0
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "speed":
            return _speed(args)
        if args.command == "benchmark":
            return _benchmark(args)
        if args.command == "train":
            return _train(args)
        if args.command == "view":
            return _view(args)
        if args.command == "montecarlo":
            return _montecarlo(args)
    except ValueError as error:
        print(f"flexlaunch: error: {error}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
