"""quadtune.ray: the costs of Ray actors equal the in-process evaluator's bit for bit, lost
actors lose no rows, a tune through Ray writes the in-process run directory, and a head
killed mid-run resumes to the uninterrupted result. One local Ray instance for the module."""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML, REPO, history_without_timing

if os.environ.get("CI"):
    # CI installs Ray: a missing one is a broken environment, not a test to skip.
    import ray
else:
    ray = pytest.importorskip("ray")
from quadtune._schedule import split_rows  # noqa: E402
from quadtune.ray import RayEvaluationError, RayEvaluator, _Actor  # noqa: E402

SET = ["sim.horizon=2"]
TUNE_SET = ["sim.horizon=0.5"]
TUNE_ARGS = dict(population=8, seed=5, time_budget=0, backend="cpu", checkpoint_every=1)
TIMINGS = {"elapsed_s", "invocation_wall_s", "evaluation_s", "host_s", "host_fraction",
           "host_s_per_generation", "evaluator"}


def _faulty_evaluator():
    """A RayEvaluator whose actors fail on request. Defined in a function, so that Ray
    ships the actor class by value (the workers cannot import this test module)."""

    class FaultyActor(_Actor):
        def __init__(self, *args):
            super().__init__(*args)
            self._fault = None

        def inject_fault(self, mode):
            """Makes the next `evaluate` fail: ``exit`` ends the actor's process (as a lost
            worker), ``raise`` raises inside it (as a lost device)."""
            assert mode in ("exit", "raise"), mode
            self._fault = mode

        def evaluate(self, x):
            fault, self._fault = self._fault, None
            if fault == "exit":
                os._exit(1)
            if fault == "raise":
                raise RuntimeError("evaluation failed: injected device loss")
            return super().evaluate(x)

    class FaultyEvaluator(RayEvaluator):
        _actor_class = FaultyActor

    return FaultyEvaluator


FaultyEvaluator = _faulty_evaluator()


@pytest.fixture(scope="module")
def cluster():
    """A local Ray instance of 2 CPUs of its own; yields its address (for subprocesses to
    join). ``address="local"`` and a temporary directory of its own: a cluster left running
    on the machine (``ray start --head``), or a stale /tmp/ray/ray_current_cluster of a
    killed driver, is neither joined nor touched."""
    # A lost worker's tasks fail after 0.1 s instead of Ray's default 1 s wait for the
    # cause of death (the killed-actor tests wait for it several times).
    key = "RAY_timeout_ms_task_wait_for_death_info"
    before = os.environ.get(key)
    os.environ[key] = "100"
    # Short: Ray's socket paths under it must stay within the 107 bytes of a Unix socket.
    temp = tempfile.mkdtemp(prefix="qt-ray-", dir="/tmp" if os.path.isdir("/tmp") else None)
    try:
        ctx = ray.init(address="local", num_cpus=2, include_dashboard=False,
                       log_to_driver=False, _temp_dir=temp)
        try:
            yield ctx.address_info["gcs_address"]
        finally:
            ray.shutdown()
    finally:
        shutil.rmtree(temp, ignore_errors=True)
        if before is None:
            del os.environ[key]
        else:
            os.environ[key] = before


def _batch(problem, n, seed=0):
    rng = np.random.default_rng(seed)
    b = problem.bounds
    x = b[:, 0] + rng.random((n, problem.n_genes)) * (b[:, 1] - b[:, 0])
    x[0] = problem.x0
    return x


def _same(a, b):
    for f in qt.Evaluation.__dataclass_fields__:
        u, v = getattr(a, f), getattr(b, f)
        assert u.dtype == v.dtype and u.shape == v.shape, f
        assert np.array_equal(u, v, equal_nan=True), f
        # Bit for bit (NaN payloads and signed zeros included).
        assert u.tobytes() == v.tobytes(), f


def _same_run(a, b):
    for name in ("best-gains.toml", "genes.csv", "population.csv", "config.toml"):
        with open(os.path.join(a, name)) as fa, open(os.path.join(b, name)) as fb:
            assert fa.read() == fb.read(), name
    assert history_without_timing(a) == history_without_timing(b)
    sa, sb = (
        {k: v for k, v in json.load(open(os.path.join(d, "summary.json"))).items()
         if k not in TIMINGS}
        for d in (a, b)
    )
    assert sa == sb


@pytest.mark.parametrize("backend", ["cpu", "reference"])
def test_costs_equal_the_in_process_evaluator(cluster, backend):
    p = qt.Problem(DEFAULT_TOML, set=SET, backend=backend)
    x = _batch(p, 2 * RayEvaluator.MIN_ROWS_MEASURED + 61 if backend == "cpu" else 13)
    ref = p.evaluate(x)
    # No time limit on the reference backend's batches.
    timeout = 600.0 if backend == "cpu" else None
    with RayEvaluator(DEFAULT_TOML, set=SET, num_actors=2, backend=backend,
                      timeout_s=timeout) as ev:
        assert ev.backend.split(" (")[0] == p.backend.split(" (")[0]
        first = ev.evaluate(x)
        assert ev.last_split == split_rows(len(x), [1, 1])  # the first batch: even
        _same(first, ref)
        # Later batches are split by the measured rates; the results do not change.
        rates = ev.rates
        if backend == "cpu":
            assert all(r is not None and r > 0 for r in rates)
        else:  # sub-batches too small to time: an even split again
            assert rates == [None, None]
        _same(ev.evaluate(x), ref)
        assert ev.last_split == split_rows(len(x), [r or 1.0 for r in rates])
        # One row, and a batch smaller than the actors.
        _same(ev.evaluate(x[3]), p.evaluate(x[3]))
        _same(ev.evaluate(x[:1]), p.evaluate(x[:1]))
        _same(ev.evaluate(x[:0]), p.evaluate(x[:0]))


def test_an_actor_killed_during_a_batch_loses_nothing(cluster):
    p = qt.Problem(DEFAULT_TOML, set=SET, backend="cpu")
    x = _batch(p, 2048, seed=1)
    ref = p.evaluate(x)
    with FaultyEvaluator(DEFAULT_TOML, set=SET, num_actors=2, backend="cpu") as ev:
        ev.evaluate(x[:64])
        # The actor's process ends on a flag while it holds its sub-batch: the sub-batch
        # runs again on the other actor (and on the restarted one).
        ray.get(ev.actors[1].inject_fault.remote("exit"))
        _same(ev.evaluate(x), ref)
        assert ev.lost_subbatches == 1 and ev.alive == [True, True]
        # Killed from outside while the batch runs.
        done = threading.Event()

        def kill():
            time.sleep(0.02)
            landed = not done.is_set()
            ray.kill(ev.actors[0], no_restart=False)
            kill.landed = landed

        t = threading.Thread(target=kill)
        t.start()
        r = ev.evaluate(x)
        done.set()
        t.join()
        _same(r, ref)
        if kill.landed:
            assert ev.lost_subbatches >= 2
        # Gone for good: the batch runs on the survivor.
        ray.kill(ev.actors[0], no_restart=True)
        _same(ev.evaluate(x[:300]), p.evaluate(x[:300]))
        assert ev.alive == [False, True]
        ray.kill(ev.actors[1], no_restart=True)
        with pytest.raises(RayEvaluationError, match="no actor left|have no actor left"):
            ev.evaluate(x[:10])


def test_an_evaluation_error_in_an_actor_is_raised_clearly(cluster):
    p = qt.Problem(DEFAULT_TOML, set=SET, backend="cpu")
    x = _batch(p, 40, seed=2)
    with FaultyEvaluator(DEFAULT_TOML, set=SET, num_actors=2, backend="cpu") as ev:
        ray.get(ev.actors[0].inject_fault.remote("raise"))
        with pytest.raises(RayEvaluationError, match=r"actor 0 .* failed on rows 0\.\.20: "
                           r"RuntimeError: evaluation failed: injected device loss"):
            ev.evaluate(x)
        # The actor is still there and the next batch is scored.
        _same(ev.evaluate(x), p.evaluate(x))
        with pytest.raises(RayEvaluationError, match="timeout_s = 0.001 s"):
            ev.timeout_s = 0.001
            ev.evaluate(np.repeat(x, 50, axis=0))


def test_bad_genes_and_settings_are_refused_before_any_actor(cluster):
    p = qt.Problem(DEFAULT_TOML, set=SET, backend="cpu")
    with RayEvaluator(DEFAULT_TOML, set=SET, num_actors=1, backend="cpu") as ev:
        x = _batch(p, 4)
        x[2, 5] = p.bounds[5, 1] + 1.0
        y = _batch(p, 3)
        y[1, 7] = -np.inf
        z = _batch(p, 2)
        z[1, 0] = -2.5e-7
        for bad in (x, x[:, :3], np.full((2, p.n_genes), np.nan), y, z):
            with pytest.raises(ValueError) as want:
                p.evaluate(bad)
            with pytest.raises(ValueError) as got:
                ev.evaluate(bad)
            assert str(got.value) == str(want.value)
    with pytest.raises(ValueError, match="num_actors = 0: expected an integer >= 1"):
        RayEvaluator(num_actors=0)
    with pytest.raises(ValueError, match="num_gpus_per_actor = -1"):
        RayEvaluator(num_gpus_per_actor=-1)
    with pytest.raises(ValueError, match="sim.horizonn|horizonn"):
        RayEvaluator(set=["sim.horizonn=1"])
    with pytest.raises(RayEvaluationError, match="did not start within"):
        RayEvaluator(num_actors=1, start_timeout_s=0.5,
                     actor_options={"resources": {"a_resource_no_node_has": 1}})


def test_a_tune_through_ray_writes_the_in_process_run_with_or_without_lost_actors(cluster, tmp_path):
    qt.tune(DEFAULT_TOML, out=tmp_path / "in", set=TUNE_SET, generations=3, quiet=True,
            **TUNE_ARGS)
    with FaultyEvaluator(DEFAULT_TOML, set=TUNE_SET, num_actors=2, backend="cpu") as ev:
        r = qt.tune(DEFAULT_TOML, out=tmp_path / "ray", set=TUNE_SET, generations=3,
                    quiet=True, evaluate=ev, **TUNE_ARGS)
        assert r.evaluator == "python callable FaultyEvaluator"
        _same_run(tmp_path / "in", tmp_path / "ray")

        # An actor lost in every generation: the run is the same.
        def lossy(x):
            ray.get(ev.actors[len(lost) % 2].inject_fault.remote("exit"))
            lost.append(len(x))
            return ev(x)

        lost = []
        qt.tune(DEFAULT_TOML, out=tmp_path / "lossy", set=TUNE_SET, generations=3,
                quiet=True, evaluate=lossy, **TUNE_ARGS)
        assert len(lost) == 4 and ev.lost_subbatches >= 4
    _same_run(tmp_path / "in", tmp_path / "lossy")


def test_an_evaluation_error_stops_the_run_with_its_checkpoint(cluster, tmp_path):
    qt.tune(DEFAULT_TOML, out=tmp_path / "in", set=TUNE_SET, generations=4, quiet=True,
            **TUNE_ARGS)
    with FaultyEvaluator(DEFAULT_TOML, set=TUNE_SET, num_actors=2, backend="cpu") as ev:
        calls = []

        def failing(x):
            calls.append(len(x))
            if len(calls) == 3:  # generation 2
                ray.get(ev.actors[1].inject_fault.remote("raise"))
            return ev(x)

        with pytest.raises(RayEvaluationError, match="injected device loss"):
            qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=TUNE_SET, generations=4,
                    quiet=True, evaluate=failing, **TUNE_ARGS)
        assert os.path.isfile(tmp_path / "r" / "checkpoint.bin")
        assert len(history_without_timing(tmp_path / "r")) == 2  # generations 0 and 1
        qt.tune(resume=tmp_path / "r", quiet=True, evaluate=ev)
    _same_run(tmp_path / "in", tmp_path / "r")


def _cli(*args):
    env = dict(os.environ)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    return [sys.executable, "-m", "quadtune", *map(str, args)], env


def test_a_head_killed_mid_run_resumes_to_the_same_result(cluster, tmp_path):
    gens = 150
    flags = ["--config", DEFAULT_TOML, "--seed", 5, "--population", 8, "--time-budget", 0,
             "--backend", "cpu", "--checkpoint-every", 1, "--generations", gens,
             "--set", TUNE_SET[0]]
    qt.tune(DEFAULT_TOML, out=tmp_path / "in", set=TUNE_SET, generations=gens, quiet=True,
            **TUNE_ARGS)
    out = tmp_path / "ray"
    cmd, env = _cli("tune", "--ray", cluster, "--num-actors", 2, "--quiet", "--out", out,
                    *flags)
    head = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "checkpoint.bin").exists():
            assert head.poll() is None, head.communicate()[1]
            assert time.monotonic() < deadline, "no checkpoint within 60 s"
            time.sleep(0.005)
        head.send_signal(signal.SIGKILL)
        head.wait(timeout=30)
    finally:
        if head.poll() is None:
            head.kill()
            head.wait()
    # Killed mid-run: no summary, fewer generations than asked.
    assert not (out / "summary.json").exists()
    assert len(history_without_timing(out)) < gens + 1
    cmd, env = _cli("tune", "--ray", cluster, "--num-actors", 2, "--quiet", "--resume", out)
    r = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    _same_run(tmp_path / "in", out)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--num-actors", "0", "--ray", "auto"], "--num-actors 0: expected an integer >= 1"),
        (["--num-actors", "2"], "--num-actors need --ray"),
        (["--num-gpus-per-actor", "1"], "--num-gpus-per-actor need --ray"),
        (["--ray", " "], "--ray: expected auto, local or a cluster address"),
        (["--timeout", "0", "--ray", "auto"], "--timeout '0': expected a number > 0"),
        (["--population", "x"], "--population 'x': expected an integer"),
        (["--dt", "fast"], "--dt 'fast': expected a number"),
        (["--optimizer", "pso"], "--optimizer: invalid choice: 'pso'"),
    ],
)
def test_cli_errors_name_the_flag(capsys, args, message):
    from quadtune.__main__ import main

    with pytest.raises(SystemExit) as e:
        main(["tune", *args])
    assert e.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--population", "1"], "tune.population = 1 is outside the allowed range [2, inf)"),
        (["--dt", "0"], "sim.dt = 0 is outside the allowed range (0, 0.1]"),
        (["--seed", "-1"], "tune.seed"),
    ],
)
def test_cli_ranges_are_the_librarys(capsys, tmp_path, args, message):
    from quadtune.__main__ import main

    assert main(["tune", *args, "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert message in capsys.readouterr().err


def test_cli_resume_takes_neither_config_nor_out(capsys):
    from quadtune.__main__ import main

    assert main(["tune", "--resume", "d", "--out", "e", "--quiet"]) == 2
    assert "give neither config nor out" in capsys.readouterr().err


def test_cli_config_errors_name_the_field(capsys, tmp_path):
    from quadtune.__main__ import main

    assert main(["tune", "--set", "tune.elitism=-1", "--out", str(tmp_path / "r"),
                 "--quiet"]) == 2
    assert "elitism" in capsys.readouterr().err


def test_import_without_ray():
    code = ("import sys; sys.modules['ray'] = None; import quadtune as qt\n"
            "try:\n qt.RayEvaluator()\nexcept ImportError as e:\n print('needs', e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "pip install ray" in r.stdout


def test_cli_in_process_run_equals_tune(tmp_path, capsys):
    from quadtune.__main__ import main

    assert main(["tune", "--config", str(DEFAULT_TOML), "--seed", "5", "--population", "8",
                 "--time-budget", "0", "--backend", "cpu", "--checkpoint-every", "1",
                 "--generations", "2", "--set", TUNE_SET[0], "--quiet",
                 "--out", str(tmp_path / "cli")]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "cli")
    qt.tune(DEFAULT_TOML, out=tmp_path / "py", set=TUNE_SET, generations=2, quiet=True,
            **TUNE_ARGS)
    _same_run(tmp_path / "cli", tmp_path / "py")


def test_cli_batch_past_its_timeout_is_a_clear_error(cluster, tmp_path, capsys):
    from quadtune.__main__ import main

    rc = main(["tune", "--ray", cluster, "--num-actors", "1", "--timeout", "0.001",
               "--population", "256", "--generations", "1", "--time-budget", "0",
               "--backend", "cpu", "--set", "sim.horizon=2", "--quiet",
               "--out", str(tmp_path / "r")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "error: the batch of 256 rows took more than timeout_s = 0.001 s" in err
