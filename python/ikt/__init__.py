"""IKT-BT from Python: run scenarios and studies in this process.

Robots share behaviour-tree knowledge by querying each other and by
eavesdropping on the answers (the four modalities QRA, QRU, EU, EBU). This
package runs the same simulator as the ``ikt`` command, on its fast
in-process layout, and gives its results back as Python objects:

- :func:`run` runs one scenario file and returns a :class:`Run` (its
  ``summary`` as a dict, its ``timeseries`` as a pandas DataFrame, its
  ``trees``); the same numbers as ``ikt run`` for the same scenario and seed.
- :func:`sweep` runs study files as ``ikt sweep`` does (progress bar, the
  same files on disk: trial folders, ``aggregate.csv``, ``trials.csv``,
  plots, ``report.md``) and returns a :class:`Study` per file.
- :func:`scenario` reads a scenario file as a run would see it (defaults
  filled in), or raises :class:`ScenarioError` naming the bad key.

Overrides are a dict, ``set={"comm_range": 500, "modality": "EBU"}``, the
same as ``--set comm_range=500 --set modality=EBU`` on the command line.

Ctrl-C stops a run the way it stops ``ikt run``: what was measured is kept
(written to ``out`` if given) and :class:`Interrupted` is raised, carrying
the partial :class:`Run`.
"""

from __future__ import annotations

import io
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from . import _ikt

__all__ = ["run", "sweep", "scenario", "comparable", "Run", "Study", "ScenarioError", "Interrupted"]
__version__: str = _ikt.__version__

PathLike = Union[str, "os.PathLike[str]"]


class ScenarioError(ValueError):
    """A scenario that cannot run: ``key`` is the dotted key at fault
    (``"robots.group[0].tree"``, ``"comm_range"``; empty if the file itself
    cannot be read) and ``reason`` says why (with the line and column for a
    tree file)."""

    def __init__(self, message: str, key: str, reason: str) -> None:
        super().__init__(message)
        self.key = key
        self.reason = reason


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run`: ``run`` holds what was measured up to then
    (``run.summary["complete"]`` is False)."""

    def __init__(self, run: "Run") -> None:
        super().__init__(f"interrupted at tick {run.summary.get('ticks_run')}: run.summary is what was measured")
        self.run = run


@dataclass
class Run:
    """One trial's results: the same as the files ``ikt run`` writes."""

    summary: Dict[str, Any]
    """``summary.json`` as a dict (``collected_over_time``, ``eq_percent``,
    ``knowledge_levels``, ``groups``, ``queries``, ``updates``, ...)."""
    timeseries: "Any"
    """``timeseries.csv`` as a pandas DataFrame, one row every 100 ticks."""
    trees: Dict[int, str] = field(default_factory=dict)
    """Each robot's final tree in stringBT, by robot id."""
    scenario_toml: str = ""
    """The scenario as run (``scenario.toml``)."""
    out: Optional[Path] = None
    """The folder the files were written to, if any."""


@dataclass
class Study:
    """One study of a sweep: its folder and its tables."""

    name: str
    dir: Path
    aggregate: "Any"
    """``aggregate.csv``: per grid point, every metric's mean and 95% CI."""
    trials: "Any"
    """``trials.csv``: one row per trial, every metric."""
    report: str
    """``report.md``: the tables and the paper's claims, tested."""
    failed: int = 0
    """Trials that failed in this sweep (they run again next time)."""


def _sets(values: Optional[Mapping[str, Any]]) -> List[str]:
    """``{"comm_range": 500}`` -> ``["comm_range=500"]`` (TOML values; a
    string is passed as the command line passes it)."""
    out = []
    for k, v in (values or {}).items():
        if isinstance(v, bool):
            text = "true" if v else "false"
        elif isinstance(v, str):
            text = v
        else:
            text = json.dumps(v)
        out.append(f"{k}={text}")
    return out


def _scenario_error(e: ValueError) -> Exception:
    if len(e.args) == 3:
        return ScenarioError(*e.args)
    return e


def _seeded(set: Optional[Mapping[str, Any]], seed: Optional[int]) -> List[str]:
    s = _sets(set)
    if seed is not None:
        s.append(f"seed={int(seed)}")
    return s


def _sweep_shard(paths, sets, out, trials, ticks, threads, index, of):
    """One executor task: the index-th of `of` slices of a sweep's trials, one at a time."""
    _, failed = _ikt.sweep(paths, sets, out, trials, ticks, 1, threads, False, (index, of), False)
    if failed:
        raise RuntimeError(f"{failed} trial(s) of shard {index}/{of} failed (kept on disk, run again next time)")
    return index


def scenario(path: PathLike, *, set: Optional[Mapping[str, Any]] = None, seed: Optional[int] = None) -> Dict[str, Any]:
    """The scenario file at ``path`` as a run sees it: every key with its
    value (defaults filled in, ``set`` applied, a group's ``tree`` file read
    into ``stringbt``). Raises :class:`ScenarioError` naming the bad key."""
    try:
        return json.loads(_ikt.scenario_json(os.fspath(path), _seeded(set, seed)))
    except ValueError as e:
        raise _scenario_error(e) from None


def run(
    path: Optional[PathLike] = None,
    *,
    seed: Optional[int] = None,
    set: Optional[Mapping[str, Any]] = None,
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
    progress: bool = True,
    resume: Optional[PathLike] = None,
) -> Run:
    """Run the scenario file at ``path`` in this process (the world and every
    robot on the in-memory bus) and return its :class:`Run`.

    ``seed`` and ``set`` override the file as ``--seed`` and ``--set`` do;
    ``threads`` (default: every core) changes the speed, never the numbers;
    ``out`` also writes the trial folder ``ikt run`` writes, checkpoints
    included; ``resume`` continues the run in that folder from its last
    checkpoint (a stopped run: no ``path``, ``seed`` or ``set``), with the
    numbers of an undisturbed run; ``progress`` draws a progress bar on a
    terminal. Raises :class:`ScenarioError` for a bad scenario and
    :class:`Interrupted` on Ctrl-C (with what was measured).
    """
    import pandas as pd

    if resume is not None and out is None:
        out = resume
    try:
        summary, csv, trees, toml, interrupted = _ikt.run(
            None if path is None else os.fspath(path),
            _seeded(set, seed),
            threads,
            None if out is None else os.fspath(out),
            progress,
            None if resume is None else os.fspath(resume),
        )
    except ValueError as e:
        raise _scenario_error(e) from None
    r = Run(
        summary=json.loads(summary),
        timeseries=pd.read_csv(io.StringIO(csv)),
        trees={int(k): v for k, v in json.loads(trees).items()},
        scenario_toml=toml,
        out=None if out is None else Path(out),
    )
    if interrupted:
        raise Interrupted(r)
    return r


def sweep(
    studies: Union[PathLike, Sequence[PathLike]],
    *,
    out: Optional[PathLike] = None,
    trials: Optional[int] = None,
    ticks: Optional[int] = None,
    set: Optional[Mapping[str, Any]] = None,
    jobs: Optional[int] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    executor: Any = None,
    shards: Optional[int] = None,
) -> Union[Study, List[Study]]:
    """Run one study file (returns its :class:`Study`) or several (a list,
    and a combined ``REPORT.md`` in ``out``) as ``ikt sweep`` does.

    ``out`` defaults to ``sweeps/<study>``; finished trials there are not run
    again. ``trials`` per grid point, a ``ticks`` cap and ``set`` overrides
    apply to every trial; ``jobs`` trials run at a time with ``threads``
    each (defaults fill the cores). Ctrl-C stops it, keeping finished trials.

    ``executor`` spreads the trials over a cluster engine: anything with
    ``submit(fn, *args)`` returning a future with ``result()`` (a
    ``concurrent.futures`` executor, dask.distributed's ``Client``, Ray's
    executor). The trials are cut into ``shards`` slices (default 16), each
    slice a task that runs its trials one at a time into ``out`` (required,
    and a folder every worker sees); then this process writes the tables,
    plots and report from what they wrote: the same files as one ``ikt
    sweep``. A failed task fails the sweep after every task has ended;
    running it again runs only the trials still missing.
    """
    import pandas as pd

    one = isinstance(studies, (str, os.PathLike))
    paths = [os.path.abspath(os.fspath(studies))] if one else [os.path.abspath(os.fspath(s)) for s in studies]
    sets = _sets(set)
    if executor is None:
        dirs, failed = _ikt.sweep(
            paths, sets, None if out is None else os.fspath(out), trials, ticks, jobs, threads, progress
        )
    else:
        if out is None:
            raise ValueError("a sweep on an executor needs out=: the folder every worker writes into")
        target = os.path.abspath(os.fspath(out))
        n = shards or 16
        if n < 1:
            raise ValueError(f"shards={n}: at least 1")
        tasks = [executor.submit(_sweep_shard, paths, sets, target, trials, ticks, threads, i, n) for i in range(1, n + 1)]
        errors = []
        for k, t in enumerate(tasks, 1):
            try:
                t.result()
            except BaseException as e:  # noqa: BLE001 - every task ends before the sweep reports
                errors.append(f"shard {k}/{n}: {e!r}")
            if progress:
                print(f"\rikt.sweep: {k}/{n} shards done", end="", file=sys.stderr, flush=True)
        if progress:
            print(file=sys.stderr)
        if errors:
            raise RuntimeError("; ".join(errors))
        dirs, failed = _ikt.sweep(paths, sets, target, trials, ticks, None, None, False, None, True)
    result = []
    for name, d in dirs:
        d = Path(d)
        report = d / "report.md"
        result.append(
            Study(
                name=name,
                dir=d,
                aggregate=pd.read_csv(d / "aggregate.csv"),
                trials=pd.read_csv(d / "trials.csv"),
                report=report.read_text() if report.exists() else "",
                failed=failed,
            )
        )
    return result[0] if one else result


def comparable(summary: Mapping[str, Any]) -> Dict[str, Any]:
    """``summary`` without the fields that depend on the process layout and
    the machine (wall time, ticks/s, the world's load, messages delivered):
    what is equal across layouts for the same scenario and seed."""
    return json.loads(_ikt.comparable(json.dumps(summary)))
