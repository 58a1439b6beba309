"""`RayEvaluator`: one population scored by several Ray actors, each holding a `Problem`.

::

    import ray, quadtune as qt
    from quadtune.ray import RayEvaluator

    ray.init()                                    # or ray.init(address="auto") on a cluster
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

Ray is imported when a `RayEvaluator` is made, so ``import quadtune`` works without it.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ._util import ConfigLike, SetLike
from .problem import _FIELDS, Evaluation, Problem, _as_batch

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
        self._fault: Optional[str] = None

    def info(self) -> dict:
        return {
            "pid": os.getpid(),
            "node": _node_name(),
            "backend": self._problem.backend,
            "backend_reason": self._problem.backend_reason,
        }

    def ping(self) -> int:
        return os.getpid()

    def evaluate(self, x: np.ndarray):
        """(the arrays of `Problem.evaluate`, the seconds the evaluation took)."""
        fault, self._fault = self._fault, None
        if fault == "exit":
            os._exit(1)
        if fault == "raise":
            raise RuntimeError("evaluation failed: injected device loss")
        t = time.perf_counter()
        d = self._problem._p.evaluate(x)
        return d, time.perf_counter() - t

    def inject_fault(self, mode: str) -> None:
        """Makes the next `evaluate` fail: ``exit`` ends the actor's process (as a lost
        worker), ``raise`` raises inside it (as a lost device)."""
        if mode not in ("exit", "raise"):
            raise ValueError(f"fault mode = {mode!r}: expected 'exit' or 'raise'")
        self._fault = mode


def _node_name() -> str:
    try:
        return os.uname().nodename
    except AttributeError:  # pragma: no cover - not on POSIX
        return "?"


def split_rows(n: int, rates: Sequence[float]) -> List[int]:
    """Rows per worker for a batch of ``n``, in proportion to ``rates`` (largest
    remainders; the counts add up to ``n``)."""
    r = np.asarray(rates, dtype=np.float64)
    if r.ndim != 1 or len(r) == 0:
        raise ValueError("rates: expected one rate per worker")
    if not np.all(np.isfinite(r)) or np.any(r < 0) or r.sum() <= 0:
        r = np.ones(len(r))
    share = r / r.sum() * n
    counts = np.floor(share).astype(np.int64)
    left = n - int(counts.sum())
    if left > 0:
        order = sorted(range(len(r)), key=lambda i: (-(share[i] - counts[i]), i))
        for i in order[:left]:
            counts[i] += 1
    return [int(c) for c in counts]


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
        config: a path, a TOML string, or None for the built-in ``configs/default.toml``
            (read here, on the driver; the actors get the resolved TOML).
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
        address: the cluster to join when Ray is not started yet (``auto``, an address, or
            None for ``ray.init()``'s default).
        actor_options: further ``.options()`` of the actors (``resources``, ``runtime_env``,
            ``scheduling_strategy``, ...).
    """

    #: Sub-batches of fewer rows do not update an actor's measured throughput.
    MIN_ROWS_MEASURED = 64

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
            ray.init(address=address)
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
        cls = ray.remote(_Actor)
        self._actors = [
            cls.options(**opts).remote(self.config_toml, sets, backend)
            for _ in range(int(num_actors))
        ]
        self._dead = [False] * len(self._actors)
        self._rates: List[Optional[float]] = [None] * len(self._actors)
        self._lock = threading.Lock()
        self.last_split: List[int] = []
        self._restarting: Dict[Any, tuple] = {}
        self.lost_subbatches = 0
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
        self._dead = []
        self._rates = []
        self._restarting = {}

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
        return [not d for d in self._dead]

    @property
    def rates(self) -> List[Optional[float]]:
        """Per actor: rows per second of evaluation on its last batch of at least
        ``MIN_ROWS_MEASURED`` rows (None before one; the split then takes the mean of the
        others, or an even split)."""
        return list(self._rates)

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
        a, single = _as_batch(x, self.n_genes)
        check_genes(a, self._bounds, self._names)
        if not self._actors:
            raise RayEvaluationError("the evaluator is closed")
        if len(a) == 0:
            d = self.problem._p.evaluate(a)
        else:
            with self._lock:
                d = self._run(a)
        if single:
            d = {k: v[0] for k, v in d.items()}
        return Evaluation(**{k: d[k] for k in _FIELDS})

    def _live(self) -> List[int]:
        return [i for i, dead in enumerate(self._dead) if not dead]

    def _shares(self, workers: List[int], n: int) -> List[int]:
        known = [self._rates[i] for i in workers if self._rates[i]]
        fill = float(np.mean(known)) if known else 1.0
        return split_rows(n, [self._rates[i] or fill for i in workers])

    def _run(self, x: np.ndarray) -> dict:
        ray = _ray()
        from ray.exceptions import ActorDiedError, ActorUnavailableError, RayActorError

        n = len(x)
        t0 = time.monotonic()
        deadline = None if self.timeout_s is None else t0 + self.timeout_s
        parts: Dict[int, dict] = {}  # first row -> arrays
        pending: Dict[Any, tuple] = {}  # ref -> (actor, lo, hi, attempts)
        # Ping ref -> (actor, since) of actors being restarted; kept from batch to batch.
        restarting: Dict[Any, tuple] = self._restarting
        waiting: Dict[int, List[tuple]] = {}  # actor -> [(lo, hi, attempts)] held for it
        new_rates: Dict[int, tuple] = {}  # actor -> (rows, seconds)

        def submit(i: int, lo: int, hi: int, attempts: int) -> None:
            ref = self._actors[i].evaluate.remote(ray.put(x[lo:hi]))
            pending[ref] = (i, lo, hi, attempts)

        def spread(lo: int, hi: int, attempts: int, lost: Optional[int] = None) -> None:
            """Rows [lo, hi) among the live actors (those restarting get theirs later)."""
            workers = self._live()
            if not workers:
                raise RayEvaluationError(
                    f"rows {lo}..{hi} of the batch have no actor left: all "
                    f"{len(self._actors)} actors are gone (max_restarts = {self.max_restarts})"
                )
            held = {a for a, _ in restarting.values()}
            if lost is not None and lost in workers:
                held.add(lost)
            start = lo
            for i, c in zip(workers, self._shares(workers, hi - lo)):
                if c == 0:
                    continue
                if i in held:
                    waiting.setdefault(i, []).append((start, start + c, attempts))
                else:
                    submit(i, start, start + c, attempts)
                start += c

        def lose(i: int, lo: int, hi: int, attempts: int, e: Exception) -> None:
            self.lost_subbatches += 1
            if attempts + 1 >= self.max_attempts:
                raise RayEvaluationError(
                    f"rows {lo}..{hi} of the batch lost their actor {attempts + 1} times "
                    f"(max_attempts = {self.max_attempts}); last: {_cause(e)}"
                ) from e
            if isinstance(e, ActorDiedError):
                self._dead[i] = True
            elif i not in {a for a, _ in restarting.values()} and not self._dead[i]:
                restarting[self._actors[i].ping.remote()] = (i, time.monotonic())
            spread(lo, hi, attempts + 1, lost=i)

        def release(i: int) -> None:
            """Hands the rows held for actor i to the live actors (it is gone)."""
            for lo, hi, attempts in waiting.pop(i, []):
                spread(lo, hi, attempts)

        workers = self._live()
        if not workers:
            raise RayEvaluationError(
                f"no actor left: all {len(self._actors)} are gone "
                f"(max_restarts = {self.max_restarts})"
            )
        self.last_split = self._shares(workers, n)
        # Actors still restarting get their rows once back, or an idle actor takes them.
        spread(0, n, 0)

        while pending or waiting:
            now = time.monotonic()
            wait_for = list(pending) + list(restarting)
            if not wait_for:
                # Rows held for actors with no ping in flight: their actors were judged
                # gone meanwhile.
                for i in list(waiting):
                    release(i)
                continue
            timeout = None if deadline is None else max(0.0, deadline - now)
            for ref, (i, since) in restarting.items():
                left = since + self.start_timeout_s - now
                timeout = left if timeout is None else min(timeout, left)
            ready, _ = ray.wait(
                wait_for, num_returns=1, timeout=None if timeout is None else max(0.0, timeout)
            )
            now = time.monotonic()
            if not ready:
                if deadline is not None and now >= deadline:
                    busy = sorted({i for i, *_ in pending.values()} | set(waiting))
                    raise _TimeoutError(
                        f"the batch of {n} rows took more than timeout_s = "
                        f"{self.timeout_s:g} s; actors {busy} had not returned "
                        f"{sum(hi - lo for _, lo, hi, _ in pending.values())} rows"
                    )
                for ref, (i, since) in list(restarting.items()):
                    if now - since >= self.start_timeout_s:
                        del restarting[ref]
                        self._dead[i] = True
                        release(i)
                continue
            ref = ready[0]
            if ref in restarting:
                i, since = restarting.pop(ref)
                try:
                    ray.get(ref)
                except RayActorError as e:
                    if isinstance(e, ActorUnavailableError) and not self._dead[i]:
                        restarting[self._actors[i].ping.remote()] = (i, since)
                        continue
                    self._dead[i] = True
                    release(i)
                    continue
                for lo, hi, attempts in waiting.pop(i, []):
                    submit(i, lo, hi, attempts)
                continue
            i, lo, hi, attempts = pending.pop(ref)
            try:
                d, secs = ray.get(ref)
            except RayActorError as e:
                lose(i, lo, hi, attempts, e)
                continue
            except Exception as e:
                raise RayEvaluationError(
                    f"actor {i} ({self.actor_info[i]['backend']} on "
                    f"{self.actor_info[i]['node']}) failed on rows {lo}..{hi}: {_cause(e)}"
                ) from e
            parts[lo] = d
            rows, total = new_rates.get(i, (0, 0.0))
            new_rates[i] = (rows + hi - lo, total + secs)
            # An actor left idle takes over rows held for one still restarting.
            if waiting and not any(j == i for j, *_ in pending.values()):
                j = next(iter(waiting))
                lo2, hi2, attempts2 = waiting[j].pop(0)
                if not waiting[j]:
                    del waiting[j]
                submit(i, lo2, hi2, attempts2)
        for i, (rows, secs) in new_rates.items():
            # A few rows cost about as much as a full set of SIMD lanes: too few to time.
            if secs > 0 and rows >= self.MIN_ROWS_MEASURED:
                self._rates[i] = rows / secs
        order = sorted(parts)
        return {k: np.concatenate([parts[lo][k] for lo in order], axis=0) for k in _FIELDS}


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
