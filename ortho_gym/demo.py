"""``python -m ortho_gym.demo``: the paper's controllers and the comparators on a dome.

Runs the equivalent of::

    ortho-gym evaluate --env OrthoGym/PolishSphere-v0 \\
        --controllers hybrid,adaptive,ilc,computed_torque,raibert_craig,impedance \\
        --episodes 4 --trials 12 --workers 2 --out results/demo duration=3.0

(3-second episodes instead of the default 8 s, so that it finishes in a few minutes on two
cores), then prints where the table and the plots are. Controllers that are not registered
or cannot be imported yet are skipped with a note. Running it again resumes into the same
directory (nothing is recomputed); ``--fresh`` starts over.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ortho_gym.cli import main as cli_main


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs.

    duration: episode length (s); episodes: per non-learning controller; trials: episodes of
    a controller that learns across episodes (enough for its learning curve to show).
    """

    env_id: str = "OrthoGym/PolishSphere-v0"
    controllers: tuple[str, ...] = (
        "hybrid",
        "adaptive",
        "ilc",
        "computed_torque",
        "raibert_craig",
        "impedance",
    )
    duration: float = 3.0
    episodes: int = 4
    trials: int = 12
    seed: int = 0
    workers: int = 2
    out_dir: Path = Path("results/demo")


def runnable_controllers(names: Sequence[str]) -> tuple[list[str], list[str]]:
    """(names that can run now, notes on the ones skipped)."""
    from ortho_gym.baselines.evaluation import controller_import_error
    from ortho_gym.baselines.registry import controller_names

    runnable, notes = [], []
    for name in names:
        if name not in controller_names():
            notes.append(f"{name}: not registered")
            continue
        error = controller_import_error(name)
        if error is not None:
            notes.append(f"{name}: cannot be imported yet ({error})")
            continue
        runnable.append(name)
    return runnable, notes


def evaluate_argv(config: DemoConfig, controllers: Sequence[str], fresh: bool) -> list[str]:
    """The ``ortho-gym`` arguments of the demo run."""
    argv = [
        "evaluate",
        "--env",
        config.env_id,
        "--controllers",
        ",".join(controllers),
        "--episodes",
        str(config.episodes),
        "--trials",
        str(config.trials),
        "--seed",
        str(config.seed),
        "--workers",
        str(config.workers),
        "--out",
        str(config.out_dir),
    ]
    if fresh:
        argv.append("--overwrite")
    return [*argv, f"duration={config.duration}"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo; returns the exit status of the evaluation."""
    parser = argparse.ArgumentParser(prog="python -m ortho_gym.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=DemoConfig.out_dir, help="output directory")
    parser.add_argument("--fresh", action="store_true", help="discard earlier demo results")
    parser.add_argument("--workers", type=int, default=DemoConfig.workers, metavar="N")
    args = parser.parse_args(argv)
    config = DemoConfig(out_dir=args.out, workers=args.workers)

    controllers, notes = runnable_controllers(config.controllers)
    for note in notes:
        print(f"note: skipping {note}")
    if not controllers:
        print("none of the demo's controllers can run", file=sys.stderr)
        return 1
    command = evaluate_argv(config, controllers, args.fresh)
    print("running: ortho-gym " + " ".join(command), flush=True)
    start = time.perf_counter()
    status = cli_main(command)
    elapsed = time.perf_counter() - start
    out = config.out_dir
    print(f"\ndemo finished in {elapsed:.0f} s (exit status {status})")
    print(f"  table:   {out / 'summary.txt'} (and {out / 'summary.json'})")
    print(f"  rows:    {out / 'episodes.csv'}")
    print(f"  plots:   {out}/*.png")
    for png in sorted(out.glob("*.png")):
        print(f"           {png.name}")
    return status


if __name__ == "__main__":
    sys.exit(main())
