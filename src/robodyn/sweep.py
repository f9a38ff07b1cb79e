"""Sweeps: a grid of independent fits, in this process or on a Dask cluster.

Each cell of a spec (:mod:`robodyn.sweep_spec`: a model kind and a seed, with the shared
options) is fitted as ``robodyn train`` fits it (the estimator from
:func:`robodyn.models.model_class`, ``fit(data, validation=validation)``: the validation data
also stop the training early) and scored with :func:`robodyn.evaluate` on the training and
the validation data. :func:`fit_cell` is a pure function of the cell and the two datasets,
run with BLAS on one thread (:func:`robodyn.parallel.single_threaded_blas`), so a cluster
and this process give the same numbers, bit for bit.

Who reads and writes what: the client (this process) reads the data files, sends the
datasets to the workers (``Client.scatter``), gets each fitted model and its scores back and
writes every file itself, atomically (:mod:`robodyn.io.atomic`). The workers need neither
the data files nor ``DIR``: only robodyn, the same version, importable.

Output in ``DIR``: ``cells/<kind>-seed<seed>.npz`` (the model) and ``.json`` (its scores),
then ``summary.json`` and ``summary.md`` (:mod:`robodyn.sweep_summary`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from . import interrupt
from .data import load_dataset
from .errors import SettingsError
from .evaluation import evaluate
from .io.atomic import atomic_write, check_writable
from .io.meta import dumps_json
from .parallel import connect_scheduler, single_threaded_blas
from .sweep_spec import Cell, SweepSpec
from .sweep_summary import summarise, write_summary

__all__ = ["fit_cell", "make_estimator", "run_sweep"]


def make_estimator(cell: Cell):
    """The estimator of one cell, built as ``robodyn train`` builds it (one process)."""
    from .models import model_class  # deferred: scipy.linalg, pinocchio, tqdm (through robodyn.models)

    options: dict[str, Any] = {"seed": cell.seed}
    for name in ("epochs", "hidden", "discretisation"):
        if getattr(cell, name) is not None:
            options[name] = getattr(cell, name)
    return model_class(cell.kind)(**options)


def _where() -> str:
    """The address of the Dask worker running this, or ``"in-process"``."""
    try:
        from distributed import get_worker  # deferred: distributed, optional (robodyn[cluster])

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "in-process"


def fit_cell(cell: Cell, data, validation) -> dict:
    """Fit and score one cell: ``{"cell", "model", "scores", "worker"}``.

    Parameters
    ----------
    cell : Cell
    data, validation : Dataset
        Training data; validation data (early stopping and scores).

    Returns
    -------
    dict
        ``model`` the fitted estimator; ``scores`` ``{"train": …, "validation": …}`` as
        :func:`robodyn.evaluate` returns them (Qav/Qmax in degrees, floors, protocols);
        ``worker`` where it ran (not part of the results).
    """
    with single_threaded_blas():
        model = make_estimator(cell)
        model.fit(data, validation=validation)
        scores = {split: evaluate(model, dataset, free_run=cell.free_run)
                  for split, dataset in (("train", data), ("validation", validation))}
    return {"cell": cell, "model": model, "scores": scores, "worker": _where()}


def _prepare_out(out: Path, cells: tuple[Cell, ...]) -> Path:
    """``DIR/cells`` made, every target checked writable: before any work."""
    if out.exists() and not out.is_dir():
        raise SettingsError(f"{str(out)[:80]}: is a file, and --out names a folder; fix: choose another --out")
    folder = out / "cells"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SettingsError(f"{str(folder)[:80]}: cannot be made ({exc.strerror or type(exc).__name__}); "
                            "fix: choose another --out") from None
    for cell in cells:
        for suffix in (".npz", ".json"):
            check_writable(folder / f"{cell.name}{suffix}")
    for name in ("summary.json", "summary.md"):
        check_writable(out / name)
    return folder


def _write_cell(folder: Path, spec: SweepSpec, result: dict) -> None:
    cell: Cell = result["cell"]
    result["model"].save(folder / f"{cell.name}.npz")
    document = {"cell": {"name": cell.name, "model": cell.kind, "seed": cell.seed, "epochs": cell.epochs,
                         "hidden": None if cell.hidden is None else list(cell.hidden),
                         "discretisation": cell.discretisation, "free_run": cell.free_run},
                "data": str(spec.data), "validation": str(spec.validation), "scores": result["scores"]}
    text = dumps_json(document, indent=2)
    atomic_write(folder / f"{cell.name}.json", lambda f: f.write(text), text=True)


def _in_process(spec: SweepSpec, data, validation, done) -> None:
    for cell in spec.cells:
        interrupt.check()
        done(fit_cell(cell, data, validation))


def _on_cluster(client, spec: SweepSpec, data, validation, done) -> None:
    from distributed import as_completed  # deferred: distributed, optional (robodyn[cluster])

    shared = client.scatter([data, validation], broadcast=True)
    # the cells dealt to the workers in turn (a hint: a worker that is gone or idle takes others'),
    # so that each starts at once on its share instead of the first one ready taking them all
    workers = sorted(client.scheduler_info()["workers"])
    futures = [client.submit(fit_cell, cell, *shared, key=f"robodyn-sweep-{cell.name}-{os.getpid()}", pure=False,
                             workers=[workers[i % len(workers)]] if workers else None, allow_other_workers=True)
               for i, cell in enumerate(spec.cells)]
    with interrupt.watch(lambda: client.cancel(futures)):
        try:
            for future in as_completed(futures, loop=client.loop):
                interrupt.check()
                done(future.result())
        except Exception:
            interrupt.check()  # the futures' end was the stop request's doing
            raise


def run_sweep(spec: SweepSpec, out: str | os.PathLike[str], *, scheduler: str | None = None) -> dict:
    """Run every cell of ``spec``, write its files in ``out``; return the summary.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        The output folder (made if missing).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``); None: every cell in this process,
        one after the other.

    Returns
    -------
    dict
        The summary (:func:`robodyn.sweep_summary.summarise`) and, under ``"workers"``,
        where each cell ran (cell name -> worker address or ``"in-process"``).
    """
    out = Path(out)
    data, validation = load_dataset(spec.data), load_dataset(spec.validation)  # refused before DIR is made
    if data.n != validation.n:
        raise SettingsError(f"{str(spec.validation)[:80]}: has {validation.n} joints and {str(spec.data)[:80]} "
                            f"{data.n}; fix: validate on a record of the same robot")
    client = None if scheduler is None else connect_scheduler(scheduler)
    try:
        folder = _prepare_out(out, spec.cells)
    except Exception:
        if client is not None:
            client.close()
        raise
    results: dict[str, dict] = {}

    def done(result: dict) -> None:
        _write_cell(folder, spec, result)
        results[result["cell"].name] = result

    if scheduler is None:
        _in_process(spec, data, validation, done)
    else:
        with client:
            _on_cluster(client, spec, data, validation, done)
    ordered = [results[cell.name] for cell in spec.cells]
    summary = summarise([(r["cell"], r["scores"]) for r in ordered])
    write_summary(out, summary)
    summary["workers"] = {r["cell"].name: r["worker"] for r in ordered}
    return summary
