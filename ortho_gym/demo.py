"""``python -m ortho_gym.demo``: the paper's controllers and the comparators on a dome.

Runs the equivalent of::

    ortho-gym evaluate --env OrthoGym/PolishSphere-v2 \\
        --controllers hybrid,adaptive,ilc,computed_torque,raibert_craig,impedance \\
        --episodes 4 --trials 12 --workers 2 --out results/demo duration=3.0

(3-second episodes instead of the default 8 s, so that it finishes in a few minutes on two
cores) through :func:`ortho_gym.evaluation.run_evaluation`, films one ``hybrid`` episode
(``videos/``, with the ``video`` extra), then prints the table and where the files are.
Running it again resumes into the same directory (nothing is recomputed); ``--fresh`` starts
over.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ortho_gym.baselines.registry import BASELINE_FAMILIES, controller_names
from ortho_gym.evaluation import EvaluationConfig, RunOptions, run_evaluation


@dataclass(frozen=True)
class DemoConfig:
    """What the demo runs.

    duration: episode length (s); episodes: per non-learning controller; trials: episodes of
    a controller that learns across episodes (enough for its learning curve to show).
    """

    env_id: str = "OrthoGym/PolishSphere-v2"
    controllers: tuple[str, ...] = controller_names(BASELINE_FAMILIES)
    duration: float = 3.0
    episodes: int = 4
    trials: int = 12
    seed: int = 0
    workers: int = 2
    out_dir: Path = Path("results/demo")


def evaluation(config: DemoConfig) -> EvaluationConfig:
    """The evaluation the demo runs."""
    return EvaluationConfig(
        env_ids=(config.env_id,),
        controllers=config.controllers,
        episodes=config.episodes,
        trials=config.trials,
        seed=config.seed,
        env_kwargs={"duration": config.duration},
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo; returns 0, or 1 when a job raised."""
    parser = argparse.ArgumentParser(prog="python -m ortho_gym.demo", description=__doc__)
    parser.add_argument("--out", type=Path, default=DemoConfig.out_dir, help="output directory")
    parser.add_argument("--fresh", action="store_true", help="discard earlier demo results")
    parser.add_argument("--workers", type=int, default=DemoConfig.workers, metavar="N")
    args = parser.parse_args(argv)
    config = DemoConfig(out_dir=args.out, workers=args.workers)
    print(
        f"demo: {', '.join(config.controllers)} on {config.env_id}, {config.duration:g} s "
        f"episodes ({config.episodes} each, {config.trials} trials of a learning controller), "
        f"{config.workers} workers, into {config.out_dir}/",
        flush=True,
    )
    start = time.perf_counter()
    try:
        outcome = run_evaluation(
            evaluation(config),
            RunOptions(out_dir=config.out_dir, overwrite=args.fresh, workers=config.workers),
        )
    except KeyboardInterrupt:
        print("\ninterrupted: run the demo again to continue", file=sys.stderr)
        return 130
    elapsed = time.perf_counter() - start
    print()
    print(outcome.table, end="")
    out = config.out_dir
    print(f"\ndemo finished in {elapsed:.0f} s")
    print(f"  table:   {out / 'summary.txt'} (and {out / 'summary.json'})")
    print(f"  rows:    {out / 'episodes.csv'}")
    print(f"  plots:   {out}/*.png")
    for png in sorted(out.glob("*.png")):
        print(f"           {png.name}")
    video = film(config)
    print(f"  video:   {video}" if video else "  video:   skipped (install the video extra)")
    for error in outcome.errors:
        print(error, file=sys.stderr)
    return 1 if outcome.errors else 0


def film(config: DemoConfig, controller: str = "hybrid") -> Path | None:
    """One episode of ``controller`` (seed ``config.seed``) as an mp4 in the demo's folder.

    None when the ``video`` extra is missing.
    """
    import gymnasium as gym

    from ortho_gym.evaluation import contact_env, run_episode
    from ortho_gym.evaluation.video import frame_stride, require_video, video_path, write_video

    try:
        require_video()
    except ValueError:
        return None
    env = gym.make(
        config.env_id, controller=controller, render_mode="rgb_array", duration=config.duration
    )
    try:
        fps = contact_env(env).metadata["render_fps"]
        stride = frame_stride(fps)
        run = run_episode(env, seed=config.seed, frame_every=stride)
    finally:
        env.close()
    path = video_path(config.out_dir, config.env_id, controller, 0)
    return write_video(path, run.frames, fps / stride)


if __name__ == "__main__":
    sys.exit(main())
