"""The Ray evaluator's scheduler, without Ray: the split by measured throughput, the
re-split of a lost worker's rows, restarts, retries and time limits."""

import random

import pytest

from quadtune._schedule import ScheduleError, Scheduler, ScheduleTimeout, Task, split_rows


def _scheduler(workers=2, **kw):
    args = dict(max_attempts=4, start_timeout_s=10.0, min_rows_measured=64, max_restarts=3)
    args.update(kw)
    return Scheduler(workers, **args)


def test_split_in_proportion_to_the_rates():
    assert split_rows(10, [1, 1]) == [5, 5]
    assert split_rows(11, [1, 1]) == [6, 5]
    assert split_rows(100, [3, 1]) == [75, 25]
    assert split_rows(7, [1, 2, 4]) == [1, 2, 4]
    assert split_rows(3, [1, 1, 1, 1]) == [1, 1, 1, 0]
    assert sum(split_rows(4097, [0.3, 7.1, 2.2])) == 4097
    # Unknown or broken rates: an even split.
    assert split_rows(4, [0, 0]) == [2, 2]
    assert split_rows(4, [float("nan"), 1]) == [2, 2]
    with pytest.raises(ValueError, match="one rate per worker"):
        split_rows(4, [])


def test_batches_are_split_by_the_measured_rates():
    s = _scheduler()
    b = s.batch(200, now=0.0)
    sends, pings = b.take()
    assert sends == [Task(0, 0, 100, 0), Task(1, 100, 200, 0)] and pings == []
    assert s.last_split == [100, 100] and not b.done
    b.returned(sends[0], 1.0)
    b.returned(sends[1], 4.0)
    assert b.done and b.take() == ([], [])
    b.finish()
    assert s.rates == [100.0, 25.0]
    b = s.batch(200, now=5.0)
    assert s.last_split == [160, 40]
    assert b.take()[0] == [Task(0, 0, 160, 0), Task(1, 160, 200, 0)]
    # Sub-batches under min_rows_measured leave the rates as they are.
    for t in list(b.pending):
        b.returned(t, 100.0)
    b.finish()
    assert s.rates == [1.6, 25.0]
    small = s.batch(20, now=9.0)
    for t in small.take()[0]:
        small.returned(t, 100.0)
    rates = list(s.rates)
    small.finish()
    assert s.rates == rates


def test_a_worker_not_measured_yet_takes_the_mean_rate():
    s = _scheduler(3)
    s.rates = [30.0, None, 10.0]
    s.batch(60, now=0.0)
    assert s.last_split == split_rows(60, [30.0, 20.0, 10.0]) == [30, 20, 10]


def test_rows_of_a_lost_worker_are_split_again_and_held_for_its_restart():
    s = _scheduler()
    b = s.batch(100, now=0.0)
    t0, t1 = b.take()[0]
    b.lost(t1, died=False, cause="ActorUnavailableError", now=1.0)
    assert s.lost_subbatches == 1 and s.restarting == {1: 1.0}
    # Half of rows 50..100 to the live worker 0, half held for worker 1, which is pinged.
    sends, pings = b.take()
    assert sends == [Task(0, 50, 75, 1)] and pings == [1]
    assert b.waiting == {1: [(75, 100, 1)]}
    b.ping_returned(1)
    assert b.take() == ([Task(1, 75, 100, 1)], []) and s.restarting == {}
    for t in list(b.pending):
        b.returned(t, 1.0)
    assert b.done and s.dead == [False, False]


def test_an_idle_worker_takes_the_rows_held_for_a_restarting_one():
    s = _scheduler()
    b = s.batch(100, now=0.0)
    t0, t1 = b.take()[0]
    b.lost(t1, died=False, cause="lost", now=1.0)
    (extra,), _ = b.take()
    b.returned(t0, 1.0)
    assert b.take() == ([], [])  # worker 0 still holds rows 50..75
    b.returned(extra, 1.0)
    assert b.take() == ([Task(0, 75, 100, 1)], []) and b.waiting == {}
    # The restarted worker, back later, finds nothing held for it.
    b.ping_returned(1)
    assert b.take() == ([], [])
    b.returned(Task(0, 75, 100, 1), 1.0)
    assert b.done


def test_a_dead_worker_gets_no_rows_again():
    s = _scheduler()
    b = s.batch(100, now=0.0)
    t0, t1 = b.take()[0]
    b.lost(t1, died=True, cause="ActorDiedError", now=1.0)
    assert b.take() == ([Task(0, 50, 100, 1)], []) and s.dead == [False, True]
    assert s.restarting == {}
    b = s.batch(10, now=2.0)
    assert b.take()[0] == [Task(0, 0, 10, 0)] and s.last_split == [10]


def test_rows_lost_max_attempts_times_fail_the_batch():
    s = _scheduler(1, max_attempts=2)
    b = s.batch(10, now=0.0)
    (t,), _ = b.take()
    b.lost(t, died=False, cause="first", now=0.0)
    assert b.take() == ([], [0]) and b.waiting == {0: [(0, 10, 1)]}
    b.ping_returned(0)
    (t,), _ = b.take()
    with pytest.raises(ScheduleError, match=r"^rows 0\.\.10 of the batch lost their actor 2 "
                       r"times \(max_attempts = 2\); last: second$"):
        b.lost(t, died=False, cause="second", now=1.0)


def test_no_worker_left():
    s = _scheduler(1)
    b = s.batch(10, now=0.0)
    (t,), _ = b.take()
    with pytest.raises(ScheduleError, match=r"^rows 0\.\.10 of the batch have no actor left: "
                       r"all 1 actors are gone \(max_restarts = 3\)$"):
        b.lost(t, died=True, cause="gone", now=0.0)
    with pytest.raises(ScheduleError, match=r"^no actor left: all 1 actors are gone"):
        s.batch(10, now=1.0)
    with pytest.raises(ScheduleError, match=r"actors are gone$"):
        Scheduler(1, max_attempts=2, start_timeout_s=1.0, min_rows_measured=1,
                  max_restarts=None).batch(1, now=0.0).lost(Task(0, 0, 1, 0), True, "x", 0.0)


def test_a_batch_past_its_time_limit():
    s = _scheduler()
    b = s.batch(100, now=5.0, timeout_s=2.0)
    t0, t1 = b.take()[0]
    assert b.wait_timeout(6.0) == 1.0 and b.wait_timeout(9.0) == 0.0
    b.expired(6.5)  # before the deadline: nothing happens
    b.returned(t0, 0.5)
    with pytest.raises(ScheduleTimeout, match=r"^the batch of 100 rows took more than "
                       r"timeout_s = 2 s; actors \[1\] had not returned 50 rows$"):
        b.expired(7.0)
    assert issubclass(ScheduleTimeout, ScheduleError)
    assert s.batch(1, now=0.0).wait_timeout(1e9) is None


def test_a_restart_past_start_timeout_counts_as_gone():
    s = _scheduler(start_timeout_s=10.0)
    b = s.batch(100, now=0.0, timeout_s=60.0)
    t0, t1 = b.take()[0]
    b.lost(t1, died=False, cause="lost", now=1.0)
    b.take()
    # The sooner of the deadline (60 s) and the restart's limit (1 + 10 s).
    assert b.wait_timeout(3.0) == 8.0
    # Still restarting: pinged again, its limit still counted from the loss.
    b.ping_unavailable(1)
    assert b.take() == ([], [1]) and s.restarting == {1: 1.0}
    b.expired(10.0)
    assert s.dead == [False, False] and b.take() == ([], [])
    b.expired(11.0)
    assert s.dead == [False, True] and s.restarting == {}
    assert b.take() == ([Task(0, 75, 100, 1)], []) and b.waiting == {}


def test_a_failed_ping_hands_the_held_rows_on():
    s = _scheduler(3)
    b = s.batch(90, now=0.0)
    t0, t1, t2 = b.take()[0]
    b.lost(t2, died=False, cause="lost", now=0.0)
    assert b.take() == ([Task(0, 60, 70, 1), Task(1, 70, 80, 1)], [2])
    b.ping_failed(2)
    assert s.dead == [False, False, True]
    assert b.take() == ([Task(0, 80, 85, 1), Task(1, 85, 90, 1)], [])
    # A ping reported unavailable for a worker already judged gone hands nothing on twice.
    b.ping_unavailable(2)
    assert b.take() == ([], [])


@pytest.mark.parametrize("seed", range(60))
def test_every_row_comes_back_once_whatever_is_lost(seed):
    """A driver that loses tasks at random (for good or for a while) and answers pings at
    random: the rows that come back cover the batch once, in order."""
    rng = random.Random(seed)
    workers = rng.randint(1, 5)
    s = _scheduler(workers, max_attempts=1000, start_timeout_s=5.0)
    pinged = []  # kept from batch to batch, as the restarts
    for batch_no in range(3):
        n = rng.randint(1, 300)
        now = 100.0 * batch_no
        b = s.batch(n, now=now)
        inflight, got = [], []
        while True:
            sends, pings = b.take()
            inflight += sends
            pinged += pings
            if b.done:
                break
            now += 1.0
            assert inflight or pinged, "rows held with nothing in flight"
            if pinged and (not inflight or rng.random() < 0.3):
                w = pinged.pop(rng.randrange(len(pinged)))
                r = rng.random()
                if r < 0.6:
                    b.ping_returned(w)
                elif r < 0.8 and len(s.live()) > 1:
                    b.ping_failed(w)
                else:
                    b.ping_unavailable(w)
                continue
            t = inflight.pop(rng.randrange(len(inflight)))
            r = rng.random()
            if r < 0.15 and len(s.live()) > 1:
                b.lost(t, died=rng.random() < 0.3, cause="lost", now=now)
            else:
                b.returned(t, 0.01 * (t.hi - t.lo) * (1 + t.worker))
                got.append((t.lo, t.hi))
            # Pings of workers no longer restarting are dropped, as the driver does.
            pinged = [w for w in pinged if w in s.restarting]
        b.finish()
        got.sort()
        assert got[0][0] == 0 and got[-1][1] == n
        assert all(a[1] == b_[0] for a, b_ in zip(got, got[1:])), got
        assert all(lo < hi for lo, hi in got)
