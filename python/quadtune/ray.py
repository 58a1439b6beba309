"""`RayEvaluator`: one population scored by several Ray actors, each holding a `Problem`.

::

    import ray, quadtune as qt
    from quadtune.ray import RayEvaluator

    ray.init(address="local")                     # or ray.init(address="auto") on a cluster
    with RayEvaluator(set=["sim.horizon=5"], num_actors=4) as ev:
        r = ev.evaluate(x)                        # the Evaluation Problem.evaluate returns
        qt.tune(out="runs/r", set=["sim.horizon=5"], evaluate=ev)

Each batch is cut into contiguous sub-batches, one per actor, sized in proportion to each
actor's throughput (rows per second of evaluation) measured on the previous batch it scored
at least ``RayEvaluator.MIN_ROWS_MEASURED`` rows of; the first batch is split evenly. The
genomes go out and the results come back through Ray's object store, and the parts are put
back together in order. Every genome's result depends on that genome alone, so the result
equals ``Problem.evaluate`` on the whole batch, bit for bit, however the batch is split.

An actor that dies while it holds a sub-batch (killed, its process lost, its node gone) does
not lose the batch: the sub-batch is split again among the actors still alive, the
restarted actor included once Ray has restarted it (``max_restarts``). An evaluation error
inside an actor (a lost GPU, out of memory), a batch that passes ``timeout_s``, or a batch
left with no actor raise :class:`RayEvaluationError`; under :func:`quadtune.tune` the run
then stops and its directory holds the last checkpoint.

Which Ray instance: ``ray.init()`` without an address (and a `RayEvaluator` made before
Ray is started, with ``address=None``) joins the cluster that ``RAY_ADDRESS`` or
``/tmp/ray/ray_current_cluster`` names, and starts one only when neither names any. That
file is left behind by a cluster that did not shut down cleanly (a killed driver, a
``ray start --head`` still running or stopped with ``kill -9``). Ray then tries to join a
cluster that may be gone, or is not the one meant, and ``ray.init(num_cpus=...)`` fails
with "When connecting to an existing cluster, num_cpus and num_gpus must not be provided".
``address="local"`` always starts a fresh instance on this machine, whatever the file says;
``address="auto"`` or ``"HOST:PORT"`` joins a running cluster on purpose. ``ray stop
--force`` ends a stale local cluster and clears the file.

Ray is imported when a `RayEvaluator` is made, so ``import quadtune`` works without it.
"""

from __future__ import annotations

import os
import threading
from dataclasses import fields
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ._schedule import ScheduleError, Scheduler, ScheduleTimeout, Task
from ._util import ConfigLike, SetLike, as_batch
from .problem import Evaluation, Problem

__all__ = ["RayEvaluator", "RayEvaluationError"]


class RayEvaluationError(RuntimeError):
    """A batch that the actors could not score: an error inside an actor, a batch past its
    time limit, or no actor left to run it."""


class _TimeoutError(RayEvaluationError, TimeoutError):
    pass


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "quadtune.ray needs Ray: pip install ray"
        ) from e
    return ray


class _Actor:
    """The body of one actor: one `Problem` of the resolved configuration."""

    def __init__(self, config_toml: str, sets: Sequence[str], backend: Optional[str]) -> None:
        self._problem = Problem(config_toml, set=list(sets), backend=backend)

    def info(self) -> dict:
        return {
            "pid": os.getpid(),
            "node": _node_name(),
            "backend": self._problem.backend,
            "backend_reason": self._problem.backend_reason,
        }

    def ping(self) -> int:
        return os.getpid()

    def evaluate(self, x: np.ndarray) -> Tuple[Evaluation, float]:
        """(`Problem.evaluate` of the (N, n) batch, the seconds the evaluation took)."""
        t = time.perf_counter()
        r = self._problem.evaluate(x)
        return r, time.perf_counter() - t


def _node_name() -> str:
    try:
        return os.uname().nodename
    except AttributeError:  # pragma: no cover - not on POSIX
        return "?"


def check_genes(x: np.ndarray, bounds: np.ndarray, names: Sequence[str]) -> None:
    """The checks of ``Problem.evaluate`` on a whole (N, n) batch, before it is split: the
    column count, then the first non-finite or out-of-bounds value (row, gene, range)."""
    n = len(names)
    if x.shape[1] != n:
        shown = ", ".join(names) if n <= 8 else ", ".join(names[:4]) + ", ..., " + ", ".join(names[-2:])
        raise ValueError(
            f"x has {x.shape[1]} columns: expected {n} (one per gene: {shown})"
        )
    lo, hi = bounds[:, 0], bounds[:, 1]
    bad = ~np.isfinite(x) | (x < lo) | (x > hi)
    if bad.any():
        r, g = (int(i) for i in np.argwhere(bad)[0])
        v = float(x[r, g])
        what = "outside its bounds" if np.isfinite(v) else "not a finite number"
        raise ValueError(
            f"x[{r}, {g}]: gene {names[g]} = {_f64(v)} is {what}; "
            f"allowed range [{_f64(lo[g])}, {_f64(hi[g])}]"
        )


def _f64(v) -> str:
    """A float as the Rust library's messages write it (``NaN``, ``inf``, ``1e-5``)."""
    v = float(v)
    if v != v:
        return "NaN"
    if v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    text = repr(v)
    if "e" in text:
        mantissa, exp = text.split("e")
        return f"{mantissa}e{int(exp)}"
    return text


class RayEvaluator:
    """Scores batches on Ray actors, each holding one :class:`~quadtune.Problem`.

    Args:
        config: a path (of a file that exists), TOML text, or None for the built-in
            ``configs/default.toml`` (read here, on the driver; the actors get the resolved
            TOML).
        set: dotted overrides like ``--set``.
        num_actors: actors to start; None for as many as the cluster's CPUs (GPUs when
            ``num_gpus_per_actor`` > 0) allow.
        num_gpus_per_actor: GPUs Ray reserves for each actor (0: CPU actors).
        num_cpus_per_actor: CPUs Ray reserves for each actor.
        backend: each actor's evaluator (``cpu``, ``reference``, ``gpu``, ``auto``); None
            takes the config's ``tune.backend``.
        cpu_threads: evaluator threads in each actor; None for ``num_cpus_per_actor``
            (so that the actors of a node do not oversubscribe its cores).
        max_restarts: times Ray restarts a lost actor (-1: without limit).
        max_task_retries: times Ray itself retries a task of a lost actor on its restarted
            self before the evaluator re-splits the sub-batch among the others.
        timeout_s: the longest a batch may take, seconds (None: no limit).
        start_timeout_s: the longest the actors may take to start, and a lost actor to be
            restarted before it counts as gone, seconds.
        max_attempts: times a sub-batch may lose its actor before the batch fails.
        address: when Ray is not started yet, what ``ray.init`` gets: ``local`` (a fresh
            instance on this machine), ``auto`` or ``HOST:PORT`` (a running cluster), or
            None for Ray's default (the cluster ``/tmp/ray/ray_current_cluster`` names, if
            any: see the module's notes on a stale one).
        actor_options: further ``.options()`` of the actors (``resources``, ``runtime_env``,
            ``scheduling_strategy``, ...).
    """

    #: Sub-batches of fewer rows do not update an actor's measured throughput.
    MIN_ROWS_MEASURED = 64
    # The class each actor runs.
    _actor_class = _Actor

    def __init__(
        self,
        config: ConfigLike = None,
        *,
        set: SetLike = None,
        num_actors: Optional[int] = None,
        num_gpus_per_actor: float = 0,
        num_cpus_per_actor: float = 1,
        backend: Optional[str] = "cpu",
        cpu_threads: Optional[int] = None,
        max_restarts: int = 3,
        max_task_retries: int = 0,
        timeout_s: Optional[float] = 600.0,
        start_timeout_s: float = 120.0,
        max_attempts: int = 4,
        address: Optional[str] = None,
        actor_options: Optional[Dict[str, Any]] = None,
    ) -> None:
        ray = _ray()
        _check_number("num_gpus_per_actor", num_gpus_per_actor, 0)
        _check_number("num_cpus_per_actor", num_cpus_per_actor, 0)
        if num_actors is not None:
            _check_int("num_actors", num_actors, 1)
        if cpu_threads is not None:
            _check_int("cpu_threads", cpu_threads, 0)
        _check_int("max_restarts", max_restarts, -1)
        _check_int("max_task_retries", max_task_retries, -1)
        _check_int("max_attempts", max_attempts, 1)
        if timeout_s is not None:
            _check_number("timeout_s", timeout_s, 0, strict=True)
        _check_number("start_timeout_s", start_timeout_s, 0, strict=True)
        # The configuration is resolved (and any error in it raised) here, before any actor.
        self.problem = Problem(config, set=set, backend="reference")
        self.config_toml = self.problem.config_toml
        self._bounds = self.problem.bounds
        self._names = self.problem.gene_names
        self.timeout_s = timeout_s
        self.start_timeout_s = float(start_timeout_s)
        self.max_attempts = int(max_attempts)
        self.max_restarts = int(max_restarts)
        if not ray.is_initialized():
            try:
                ray.init(address=address)
            except (ConnectionError, ValueError, RuntimeError) as e:
                raise RayEvaluationError(
                    f"address = {address!r}: Ray could not start or join a cluster ({e}); "
                    "without an address Ray joins the one RAY_ADDRESS or "
                    "/tmp/ray/ray_current_cluster names, which a cluster that did not shut "
                    "down cleanly leaves behind: address='local' starts a fresh instance, "
                    "`ray stop --force` clears a stale one"
                ) from e
        if num_actors is None:
            res = ray.cluster_resources()
            if num_gpus_per_actor > 0:
                num_actors = int(res.get("GPU", 0) // num_gpus_per_actor)
                what = f"GPUs ({res.get('GPU', 0):g}) for num_gpus_per_actor = {num_gpus_per_actor}"
            else:
                per = num_cpus_per_actor if num_cpus_per_actor > 0 else 1
                num_actors = int(res.get("CPU", 0) // per)
                what = f"CPUs ({res.get('CPU', 0):g}) for num_cpus_per_actor = {num_cpus_per_actor}"
            if num_actors < 1:
                raise ValueError(f"num_actors: the cluster has too few {what}")
        threads = cpu_threads
        if threads is None:
            threads = max(1, int(num_cpus_per_actor)) if num_cpus_per_actor > 0 else 1
        sets = [f"tune.cpu_threads={int(threads)}"]
        opts = dict(
            num_cpus=num_cpus_per_actor,
            num_gpus=num_gpus_per_actor,
            max_restarts=max_restarts,
            max_task_retries=max_task_retries,
        )
        opts.update(actor_options or {})
        cls = ray.remote(self._actor_class)
        self._actors = [
            cls.options(**opts).remote(self.config_toml, sets, backend)
            for _ in range(int(num_actors))
        ]
        self._schedule = self._scheduler(len(self._actors))
        # Ping ref -> actor, of the actors restarting; kept from batch to batch.
        self._pings: Dict[Any, int] = {}
        self._lock = threading.Lock()
        try:
            self.actor_info = self._start()
        except BaseException:
            self.close()
            raise

    # ---- set-up and tear-down ----

    def _start(self) -> List[dict]:
        ray = _ray()
        refs = [a.info.remote() for a in self._actors]
        try:
            ready, rest = ray.wait(refs, num_returns=len(refs), timeout=self.start_timeout_s)
        except Exception as e:  # pragma: no cover - Ray's own failures
            raise RayEvaluationError(f"the actors did not start: {e}") from e
        if rest:
            raise _TimeoutError(
                f"{len(rest)} of {len(refs)} actors did not start within start_timeout_s = "
                f"{self.start_timeout_s:g} s (does the cluster have the CPUs/GPUs asked for: "
                f"{len(refs)} actors?)"
            )
        out = []
        for i, ref in enumerate(refs):
            try:
                out.append(ray.get(ref))
            except Exception as e:
                raise RayEvaluationError(f"actor {i} could not start: {_cause(e)}") from e
        return out

    def close(self) -> None:
        """Ends the actors (idempotent)."""
        ray = _ray()
        for a in getattr(self, "_actors", []):
            try:
                ray.kill(a, no_restart=True)
            except Exception:
                pass
        self._actors = []
        self._schedule = self._scheduler(0)
        self._pings = {}

    def _scheduler(self, workers: int) -> Scheduler:
        return Scheduler(
            workers,
            max_attempts=self.max_attempts,
            start_timeout_s=self.start_timeout_s,
            min_rows_measured=self.MIN_ROWS_MEASURED,
            max_restarts=self.max_restarts,
        )

    def __enter__(self) -> "RayEvaluator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- what it holds ----

    @property
    def actors(self) -> list:
        """The actor handles (for ``ray.kill`` and the like)."""
        return list(self._actors)

    @property
    def num_actors(self) -> int:
        return len(self._actors)

    @property
    def alive(self) -> List[bool]:
        """Per actor: not known to be gone for good."""
        return [not d for d in self._schedule.dead]

    @property
    def rates(self) -> List[Optional[float]]:
        """Per actor: rows per second of evaluation on its last batch of at least
        ``MIN_ROWS_MEASURED`` rows (None before one; the split then takes the mean of the
        others, or an even split)."""
        return list(self._schedule.rates)

    @property
    def last_split(self) -> List[int]:
        """The rows of the last batch per live actor, as first split."""
        return list(self._schedule.last_split)

    @property
    def lost_subbatches(self) -> int:
        """Sub-batches that lost their actor and were split again."""
        return self._schedule.lost_subbatches

    @property
    def backend(self) -> str:
        return self.actor_info[0]["backend"] if self.actor_info else "?"

    @property
    def gene_names(self) -> list:
        return self._names

    @property
    def n_genes(self) -> int:
        return len(self._names)

    @property
    def bounds(self) -> np.ndarray:
        return self._bounds

    def __repr__(self) -> str:
        return f"RayEvaluator({self.num_actors} actors, backend {self.backend!r})"

    # ---- scoring ----

    def __call__(self, x) -> Evaluation:
        """As :meth:`evaluate`: the callable that ``tune(evaluate=...)`` takes."""
        return self.evaluate(x)

    def evaluate(self, x) -> Evaluation:
        """Scores an (N, n) batch (or one (n,) row) on the actors; returns what
        :meth:`Problem.evaluate` returns for it.

        Raises:
            ValueError: a wrong shape, a non-finite value or a gene outside its bounds.
            RayEvaluationError: an error inside an actor, the batch past ``timeout_s``,
                or no actor left.
        """
        a, single = as_batch(x, self.n_genes)
        check_genes(a, self._bounds, self._names)
        if not self._actors:
            raise RayEvaluationError("the evaluator is closed")
        if len(a) == 0:
            r = self.problem.evaluate(a)
        else:
            with self._lock:
                r = self._run(a)
        if single:
            r = Evaluation(**{f.name: getattr(r, f.name)[0] for f in fields(Evaluation)})
        return r

    def _run(self, x: np.ndarray) -> Evaluation:
        """Runs the batch's schedule: sends its tasks and pings, reports what comes back."""
        ray = _ray()
        from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError

        try:
            batch = self._schedule.batch(len(x), time.monotonic(), self.timeout_s)
        except ScheduleError as e:
            raise RayEvaluationError(str(e)) from None
        tasks: Dict[Any, Task] = {}  # ref -> task
        pings = self._pings
        parts: Dict[int, Evaluation] = {}  # first row -> scores

        def send() -> None:
            sends, new_pings = batch.take()
            for t in sends:
                tasks[self._actors[t.worker].evaluate.remote(ray.put(x[t.lo : t.hi]))] = t
            for i in new_pings:
                pings[self._actors[i].ping.remote()] = i
            # Pings of actors no longer waited for (judged gone) are dropped.
            for ref, i in list(pings.items()):
                if i not in self._schedule.restarting:
                    del pings[ref]

        try:
            send()
            while not batch.done:
                ready, _ = ray.wait(
                    list(tasks) + list(pings),
                    num_returns=1,
                    timeout=batch.wait_timeout(time.monotonic()),
                )
                if not ready:
                    batch.expired(time.monotonic())
                elif ready[0] in pings:
                    i = pings.pop(ready[0])
                    try:
                        ray.get(ready[0])
                    except ActorUnavailableError:
                        batch.ping_unavailable(i)
                    except RayActorError:
                        batch.ping_failed(i)
                    else:
                        batch.ping_returned(i)
                else:
                    t = tasks.pop(ready[0])
                    try:
                        r, secs = ray.get(ready[0])
                    except RayActorError as e:
                        died = isinstance(e, ActorDiedError)
                        batch.lost(t, died, _cause(e), time.monotonic())
                    except Exception as e:
                        info = self.actor_info[t.worker]
                        raise RayEvaluationError(
                            f"actor {t.worker} ({info['backend']} on {info['node']}) failed "
                            f"on rows {t.lo}..{t.hi}: {_cause(e)}"
                        ) from e
                    else:
                        parts[t.lo] = r
                        batch.returned(t, secs)
                send()
        except ScheduleTimeout as e:
            raise _TimeoutError(str(e)) from None
        except ScheduleError as e:
            raise RayEvaluationError(str(e)) from None
        batch.finish()
        order = sorted(parts)
        return Evaluation(
            **{
                f.name: np.concatenate([getattr(parts[lo], f.name) for lo in order], axis=0)
                for f in fields(Evaluation)
            }
        )


def _cause(e: BaseException) -> str:
    """The message of a Ray error without its remote traceback."""
    c = getattr(e, "cause", None)
    if c is not None and c is not e:
        return f"{type(c).__name__}: {c}"
    text = str(e).strip()
    return text.splitlines()[-1] if text else type(e).__name__


def _check_int(name: str, v: Any, lo: int) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"{name} = {v!r}: expected an integer >= {lo}")


def _check_number(name: str, v: Any, lo: float, strict: bool = False) -> None:
    ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    if ok:
        f = float(v)
        ok = np.isfinite(f) and (f > lo if strict else f >= lo)
    if not ok:
        raise ValueError(
            f"{name} = {v!r}: expected a number {'>' if strict else '>='} {lo:g}"
        )
