"""`tune`: a whole tuning run, as ``quadtune-gpu tune``, with its run directory."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from . import _quadtune
from ._util import ConfigLike, SetLike, as_scores, config_source, overrides


@dataclass(frozen=True)
class TuneResult:
    """The end of a run.

    Attributes:
        dir: the run directory (``best-gains.toml``, ``history.csv``, ...).
        reason: why it stopped (``max-generations``, ``time-budget``, ``max-evaluations``,
            ``stalled``, ``target-reached``, ``converged``, ``interrupted``).
        reason_text: the same in words.
        best: the best gene vector; best_score its score; best_opi its OPI (J1 + J2,
            as summary.json's best_opi).
        best_gains_toml: the gains ``best-gains.toml`` holds: those of ``best``, or the
            margin filter's choice.
        margin_filter: summary.json's ``margin_filter`` (a dict: ``candidates``,
            ``checked`` with each candidate's margins, ``met``, ``chosen``, ``closest``,
            ``message``, ...) when ``[requirements] margins`` and ``tune.margin_filter``
            ask for the filter; None otherwise.
    """

    dir: str
    reason: str
    reason_text: str
    interrupted: bool
    generation: int
    evaluations: int
    elapsed_s: float
    best: np.ndarray
    best_score: float
    best_diverged: bool
    best_objectives: Optional[tuple]
    best_opi: float
    gene_names: list
    evaluator: str
    best_gains_toml: str
    config_toml: str
    margin_filter: Optional[dict] = None

    @property
    def best_gains_file(self) -> str:
        return os.path.join(self.dir, "best-gains.toml")


_RESULT_FIELDS = tuple(f for f in TuneResult.__dataclass_fields__ if f != "margin_filter")


def _progress_printer(stream):
    def show(h: dict) -> None:
        print(
            f"gen {h['generation']} best {h['best']:.6f} (ever {h['best_ever']:.6f}) "
            f"mean {h['mean']:.6f} diverged {h['diverged']} evals {h['evaluations']} "
            f"{h['evals_per_s']:.0f} evals/s elapsed {h['elapsed_s']:.1f} s",
            file=stream,
            flush=True,
        )

    return show


def tune(
    config: ConfigLike = None,
    *,
    out: "str | os.PathLike[str] | None" = None,
    evaluate: Optional[Callable[[np.ndarray], Any]] = None,
    resume: "str | os.PathLike[str] | None" = None,
    quiet: bool = False,
    set: SetLike = None,
    progress: Optional[Callable[[dict], None]] = None,
    **overrides_: Any,
) -> TuneResult:
    """Runs the tuner to a stop criterion and writes the run directory, as
    ``quadtune-gpu tune --config CONFIG --out OUT [--set ...] [--FLAG ...]``.

    Args:
        config: a path (of a file that exists), TOML text, or None for
            ``configs/default.toml``.
        out: the run directory (must not hold a run already).
        evaluate: None to evaluate in-process on ``tune.backend``, or a callable
            ``evaluate(x) -> scores`` taking an (N, n) array and returning (N,) scores, an
            :class:`Evaluation` or a dict of its fields (the seam for remote evaluators).
        resume: a run directory to continue from its checkpoint (stop criteria, the
            checkpoint interval and the backend may change; config and out not given).
        quiet: no progress lines, and no note that `auto` runs on the CPU, on stderr.
        set: dotted overrides like ``--set``.
        progress: called with each generation's history row (a dict) instead of the
            progress lines.
        **overrides_: the flags of ``tune``: any ``[tune]`` field (``population``,
            ``generations``, ``seed``, ``optimizer``, ``max_evaluations``,
            ``time_budget`` or ``time_budget_s``, ``target_opi``, ...), plus ``dt``,
            ``horizon`` (``sim.dt``, ``sim.horizon``), ``vehicle`` (a preset or vehicle
            file, as ``--vehicle``), ``gains`` (a gains file for the
            config's [gains]) and ``adapters`` (``gpu.adapters``: ``"all"``, a count, or
            indices / names).

    A KeyboardInterrupt (Ctrl-C) during the run stops it after the current generation and
    saves the run directory, as Ctrl-C does in the CLI; the result's ``reason`` is then
    ``interrupted``. One raised inside ``evaluate`` ends the run at once (the directory
    holds the last checkpoint) and is raised again.
    """
    spec = _spec(config, set, overrides_, out=out, resume=resume)
    wrapped = None
    name = None
    if evaluate is not None:
        if not callable(evaluate):
            raise ValueError("evaluate: expected a callable evaluate(x) -> scores")

        def wrapped(x):
            return as_scores(evaluate(x))

        name = "python callable " + getattr(evaluate, "__qualname__", type(evaluate).__name__)
    if progress is None and not quiet:
        progress = _progress_printer(sys.stderr)
    d = _quadtune.tune(spec, wrapped, name, progress, None if quiet else _print_note)
    fields = {k: d[k] for k in _RESULT_FIELDS}
    fields["best"] = np.asarray(d["best"], dtype=np.float64)
    mf = d["margin_filter_json"]
    fields["margin_filter"] = None if mf is None else json.loads(mf)
    return TuneResult(**fields)


def _print_note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr, flush=True)


def _spec(config: ConfigLike, set: SetLike, flags: dict, out=None, resume=None):
    """The library's run spec: the keywords are resolved there, as the CLI's flags are."""
    path, text = config_source(config)
    return _quadtune.RunSpec(
        path,
        text,
        overrides(set),
        dict(flags),
        None if out is None else os.fspath(out),
        None if resume is None else os.fspath(resume),
    )


def resolve_config(
    config: ConfigLike = None,
    *,
    set: SetLike = None,
    out: Optional[os.PathLike] = None,
    resume: Optional[os.PathLike] = None,
    **overrides_: Any,
) -> str:
    """The configuration ``tune`` would run, as TOML (``tune --dump-config``): for
    ``resume``, the run's config.toml with the changes a resume allows."""
    return _spec(config, set, overrides_, out=out, resume=resume).config_toml()
