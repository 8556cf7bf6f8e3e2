"""``megapick dataset``: render a synthetic, labelled RGB-D dataset of blocks on the table."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "generate synthetic labelled RGB-D frames (PNG + JSON) for detector training/evaluation"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n", type=int, required=True, help="number of frames")
    parser.add_argument("--out", type=Path, required=True, help="output folder (outside the repo, or git-ignored)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (frame i uses default_rng([seed, i]))")
    parser.add_argument("--start", type=int, default=0, help="first frame index (to extend a dataset)")
    parser.add_argument("--min-blocks", type=int, default=1, help="fewest blocks per frame (default 1)")
    parser.add_argument("--max-blocks", type=int, default=10, help="most blocks per frame (default 10)")
    parser.add_argument(
        "--patches", type=int, default=3, help="most occluding patches per frame (default 3; more: more hidden blocks)"
    )


def run(args: argparse.Namespace) -> int:
    from megapick.console import console, progress
    from megapick.data.dataset import DatasetConfig, generate

    config = DatasetConfig(min_blocks=args.min_blocks, max_blocks=args.max_blocks, patches=args.patches)
    with progress() as bar:
        task = bar.add_task(f"frames (seed {args.seed})", total=args.n)
        generate(args.n, args.out, args.seed, config, start=args.start, on_frame=lambda i: bar.advance(task))
    console.print(f"{args.n} frames written to {args.out}")
    return 0
