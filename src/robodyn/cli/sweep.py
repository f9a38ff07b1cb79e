"""``robodyn sweep SPEC.json [--scheduler ADDRESS] --out DIR``: a grid of fits (:mod:`robodyn.sweep`)."""

from __future__ import annotations

from .common import refuse_same

__all__ = ["add_sweep_parser", "cmd_sweep"]


def add_sweep_parser(sub) -> None:
    """Register the ``sweep`` verb on the subparsers ``sub``."""
    sw = sub.add_parser("sweep", help="a grid of independent fits (kinds x seeds) in this process or on a Dask "
                                      "cluster; one model and one scores file per cell, and a summary")
    sw.add_argument("spec", metavar="SPEC.json",
                    help='the grid, e.g. {"data": "train.npz", "validation": "test.npz", "models": ["niim", "iim"], '
                         '"seeds": [0, 1, 2], "epochs": 20}; optional "hidden", "discretisation", "free_run" (default false); paths relative '
                         "to the spec's folder or absolute")
    sw.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="a Dask scheduler (tcp://host:8786; needs robodyn[cluster]): the cells run on its workers, "
                         "which need robodyn but neither the data nor DIR (this process reads and writes every "
                         "file); default: every cell in this process, with the same numbers")
    sw.add_argument("--out", required=True, metavar="DIR", help="output folder (made if missing)")


def cmd_sweep(args) -> None:
    from ..sweep import run_sweep  # deferred: numpy, kept out of the CLI's start
    from ..sweep_spec import load_spec  # deferred: numpy, kept out of the CLI's start
    from ..sweep_summary import format_summary  # deferred: numpy, kept out of the CLI's start

    spec = load_spec(args.spec)
    refuse_same(args.out, args.spec, spec.data, spec.validation)
    summary = run_sweep(spec, args.out, scheduler=args.scheduler)
    print(format_summary(summary))
    workers = sorted(set(summary["workers"].values()))
    print(f"wrote {args.out}/cells ({len(summary['cells'])} models and scores), {args.out}/summary.json and "
          f"summary.md; ran on {', '.join(workers)}")
