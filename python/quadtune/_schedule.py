"""`Scheduler`: which rows of a batch go to which worker, and what becomes of a worker's
rows when it is lost.

Each batch is cut into contiguous sub-batches, one per live worker, sized in proportion to
each worker's measured throughput (rows per second). A sub-batch whose worker is lost is
split again among the workers still alive; a worker that may come back (a restarting Ray
actor) is pinged and its share held for it until it answers, or handed to a worker left
idle. Nothing here knows Ray: the driver (:mod:`quadtune.ray`) sends the tasks and pings a
:class:`Batch` asks for, and reports to it what came back, with the time (``now``,
seconds of a monotonic clock) of each report.
"""

from __future__ import annotations

from typing import Dict, List, NamedTuple, Optional, Sequence, Set, Tuple

import numpy as np

__all__ = ["Batch", "ScheduleError", "ScheduleTimeout", "Scheduler", "Task", "split_rows"]


class ScheduleError(RuntimeError):
    """A batch that cannot be completed: no worker left, or rows lost too often."""


class ScheduleTimeout(ScheduleError):
    """A batch past its time limit."""


class Task(NamedTuple):
    """Rows [lo, hi) of the batch sent to one worker; ``attempts``: workers they lost."""

    worker: int
    lo: int
    hi: int
    attempts: int


def split_rows(n: int, rates: Sequence[float]) -> List[int]:
    """Rows per worker for a batch of ``n``, in proportion to ``rates`` (largest
    remainders; the counts add up to ``n``). Rates that are not all finite, non-negative
    and of positive sum give an even split."""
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


class Scheduler:
    """What is known of the workers from batch to batch: who is gone, who is restarting,
    and each one's measured throughput.

    Args:
        workers: how many.
        max_attempts: times a sub-batch may lose its worker before the batch fails.
        start_timeout_s: the longest a restarting worker may take to answer its ping
            before it counts as gone, seconds.
        min_rows_measured: a worker's throughput is measured on batches where it scored at
            least this many rows (a few rows cost about as much as a full set of SIMD
            lanes: too few to time).
        max_restarts: the restarts a lost worker is given, named in the errors (None: not
            named).
    """

    def __init__(
        self,
        workers: int,
        *,
        max_attempts: int,
        start_timeout_s: float,
        min_rows_measured: int,
        max_restarts: Optional[int] = None,
    ) -> None:
        self.dead = [False] * int(workers)
        self.rates: List[Optional[float]] = [None] * int(workers)
        # Worker -> when it was lost; each has one ping in flight.
        self.restarting: Dict[int, float] = {}
        self.max_attempts = int(max_attempts)
        self.start_timeout_s = float(start_timeout_s)
        self.min_rows_measured = int(min_rows_measured)
        self.max_restarts = max_restarts
        self.lost_subbatches = 0
        self.last_split: List[int] = []

    @property
    def workers(self) -> int:
        return len(self.dead)

    def live(self) -> List[int]:
        return [i for i, dead in enumerate(self.dead) if not dead]

    def shares(self, workers: List[int], n: int) -> List[int]:
        """Rows of ``n`` per worker of ``workers``: by measured rate, a worker not measured
        yet taking the mean of the others (an even split when none is measured)."""
        known = [self.rates[i] for i in workers if self.rates[i]]
        fill = float(np.mean(known)) if known else 1.0
        return split_rows(n, [self.rates[i] or fill for i in workers])

    def gone_text(self) -> str:
        hint = "" if self.max_restarts is None else f" (max_restarts = {self.max_restarts})"
        return f"all {self.workers} actors are gone{hint}"

    def batch(self, n: int, now: float, timeout_s: Optional[float] = None) -> "Batch":
        """The schedule of a batch of ``n`` rows (``n`` >= 1) starting at ``now``, with
        at most ``timeout_s`` seconds to complete (None: no limit)."""
        return Batch(self, n, now, timeout_s)


class Batch:
    """One batch's schedule. After it is made and after every report, :meth:`take` gives
    the tasks to send and the workers to ping; the batch is complete when :attr:`done`.
    Until then a task or a ping is in flight: rows are held only for a worker that
    restarts, and each of those has its ping out."""

    def __init__(self, s: Scheduler, n: int, now: float, timeout_s: Optional[float]) -> None:
        self._s = s
        self.n = int(n)
        self.timeout_s = timeout_s
        self.deadline = None if timeout_s is None else now + float(timeout_s)
        self.pending: Set[Task] = set()
        # Worker -> rows held for it while it restarts: [(lo, hi, attempts)].
        self.waiting: Dict[int, List[Tuple[int, int, int]]] = {}
        self._sends: List[Task] = []
        self._pings: List[int] = []
        self._measured: Dict[int, Tuple[int, float]] = {}  # worker -> (rows, seconds)
        workers = s.live()
        if not workers:
            raise ScheduleError(f"no actor left: {s.gone_text()}")
        s.last_split = s.shares(workers, self.n)
        # Workers still restarting get their rows once back, or an idle one takes them.
        self._spread(0, self.n, 0)

    # ---- what the driver does next ----

    def take(self) -> Tuple[List[Task], List[int]]:
        """(tasks to send, workers to ping) since the last call."""
        sends, pings = self._sends, self._pings
        self._sends, self._pings = [], []
        return sends, pings

    @property
    def done(self) -> bool:
        return not self.pending and not self.waiting

    def wait_timeout(self, now: float) -> Optional[float]:
        """The longest the driver may wait for the next report, seconds (None: no limit):
        to the deadline, or to the first restarting worker's start timeout."""
        t = None if self.deadline is None else self.deadline - now
        for since in self._s.restarting.values():
            left = since + self._s.start_timeout_s - now
            t = left if t is None else min(t, left)
        return None if t is None else max(0.0, t)

    # ---- reports ----

    def returned(self, task: Task, seconds: float) -> None:
        """A task's rows came back, scored in ``seconds``."""
        self.pending.remove(task)
        i = task.worker
        rows, total = self._measured.get(i, (0, 0.0))
        self._measured[i] = (rows + task.hi - task.lo, total + float(seconds))
        # A worker left idle takes over rows held for one still restarting.
        if self.waiting and not any(t.worker == i for t in self.pending):
            j = next(iter(self.waiting))
            lo, hi, attempts = self.waiting[j].pop(0)
            if not self.waiting[j]:
                del self.waiting[j]
            self._send(i, lo, hi, attempts)

    def lost(self, task: Task, died: bool, cause: str, now: float) -> None:
        """A task's worker was lost before its rows came back: for good (``died``), or it
        may restart (it is then pinged). The rows are split again among the live workers.

        Raises:
            ScheduleError: the rows lost their worker ``max_attempts`` times.
        """
        s = self._s
        self.pending.remove(task)
        i, lo, hi, attempts = task
        s.lost_subbatches += 1
        if attempts + 1 >= s.max_attempts:
            raise ScheduleError(
                f"rows {lo}..{hi} of the batch lost their actor {attempts + 1} times "
                f"(max_attempts = {s.max_attempts}); last: {cause}"
            )
        if died:
            s.dead[i] = True
        elif i not in s.restarting and not s.dead[i]:
            s.restarting[i] = now
            self._pings.append(i)
        self._spread(lo, hi, attempts + 1, lost=i)

    def ping_returned(self, worker: int) -> None:
        """A restarting worker answered: it gets the rows held for it."""
        self._s.restarting.pop(worker, None)
        for lo, hi, attempts in self.waiting.pop(worker, []):
            self._send(worker, lo, hi, attempts)

    def ping_unavailable(self, worker: int) -> None:
        """A restarting worker's ping failed while it is still restarting: it is pinged
        again (its start timeout still counts from when it was lost)."""
        if self._s.dead[worker]:
            self.ping_failed(worker)
        else:
            self._pings.append(worker)

    def ping_failed(self, worker: int) -> None:
        """A restarting worker is gone for good: its held rows go to the others."""
        self._s.restarting.pop(worker, None)
        self._gone(worker)

    def expired(self, now: float) -> None:
        """Nothing came back within :meth:`wait_timeout`: the batch is past its deadline,
        or restarting workers past their start timeout are gone.

        Raises:
            ScheduleTimeout: ``now`` is past the deadline.
        """
        s = self._s
        if self.deadline is not None and now >= self.deadline:
            busy = sorted({t.worker for t in self.pending} | set(self.waiting))
            raise ScheduleTimeout(
                f"the batch of {self.n} rows took more than timeout_s = "
                f"{self.timeout_s:g} s; actors {busy} had not returned "
                f"{sum(t.hi - t.lo for t in self.pending)} rows"
            )
        for i, since in list(s.restarting.items()):
            if now - since >= s.start_timeout_s:
                del s.restarting[i]
                self._gone(i)

    def finish(self) -> None:
        """The batch is complete: the throughput of each worker that scored enough rows."""
        for i, (rows, secs) in self._measured.items():
            if secs > 0 and rows >= self._s.min_rows_measured:
                self._s.rates[i] = rows / secs

    # ---- the rules ----

    def _send(self, i: int, lo: int, hi: int, attempts: int) -> None:
        t = Task(i, lo, hi, attempts)
        self.pending.add(t)
        self._sends.append(t)

    def _spread(self, lo: int, hi: int, attempts: int, lost: Optional[int] = None) -> None:
        """Rows [lo, hi) among the live workers (those restarting get theirs later)."""
        s = self._s
        workers = s.live()
        if not workers:
            raise ScheduleError(
                f"rows {lo}..{hi} of the batch have no actor left: {s.gone_text()}"
            )
        held = set(s.restarting)
        if lost is not None and lost in workers:
            held.add(lost)
        start = lo
        for i, c in zip(workers, s.shares(workers, hi - lo)):
            if c == 0:
                continue
            if i in held:
                self.waiting.setdefault(i, []).append((start, start + c, attempts))
            else:
                self._send(i, start, start + c, attempts)
            start += c

    def _gone(self, i: int) -> None:
        self._s.dead[i] = True
        self._release(i)

    def _release(self, i: int) -> None:
        """Hands the rows held for worker i to the live workers."""
        for lo, hi, attempts in self.waiting.pop(i, []):
            self._spread(lo, hi, attempts)
