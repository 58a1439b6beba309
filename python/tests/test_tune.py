"""tune: the run directory equals the CLI's for the same seed, resume included; the
Python-callable seam; Ctrl-C; errors."""

import json
import os
import re
import signal
import threading

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML, history_without_timing

SET = "sim.horizon=0.5"
ARGS = dict(population=8, seed=4, time_budget=0, backend="cpu", checkpoint_every=1)
CLI_ARGS = ["--population", 8, "--seed", 4, "--time-budget", 0, "--backend", "cpu",
            "--checkpoint-every", 1]
TIMINGS = {"elapsed_s", "invocation_wall_s", "evaluation_s", "host_s", "host_fraction",
           "host_s_per_generation"}


def _summary(d):
    with open(os.path.join(d, "summary.json")) as f:
        s = json.load(f)
    return {k: v for k, v in s.items() if k not in TIMINGS}


def _same_run(a, b, evaluator=True):
    for name in ("best-gains.toml", "genes.csv", "population.csv", "config.toml"):
        with open(os.path.join(a, name)) as fa, open(os.path.join(b, name)) as fb:
            assert fa.read() == fb.read(), name
    assert history_without_timing(a) == history_without_timing(b)
    sa, sb = _summary(a), _summary(b)
    if not evaluator:
        sa.pop("evaluator"), sb.pop("evaluator")
    assert sa == sb


def test_run_directory_equals_the_cli(cli, tmp_path):
    cli("tune", "--config", DEFAULT_TOML, "--set", SET, "--generations", 3, *CLI_ARGS,
        "--out", tmp_path / "cli")
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "py", set=[SET], generations=3, quiet=True, **ARGS)
    _same_run(tmp_path / "cli", tmp_path / "py")
    assert r.reason == "max-generations" and r.generation == 3
    assert r.dir == str(tmp_path / "py")
    assert r.best.shape == (72,) and len(r.gene_names) == 72
    assert r.best_score == _summary(r.dir)["best_score"]
    assert r.best_opi == _summary(r.dir)["best_opi"]
    assert r.evaluations == _summary(r.dir)["evaluations"] < 8 * 4  # known elites not rerun
    assert os.path.isfile(r.best_gains_file)


def test_resume_equals_the_cli(cli, tmp_path):
    cli("tune", "--config", DEFAULT_TOML, "--set", SET, "--generations", 2, *CLI_ARGS,
        "--out", tmp_path / "cli")
    cli("tune", "--resume", tmp_path / "cli", "--generations", 4)
    qt.tune(DEFAULT_TOML, out=tmp_path / "py", set=[SET], generations=2, quiet=True, **ARGS)
    r = qt.tune(resume=tmp_path / "py", generations=4, quiet=True)
    assert r.generation == 4
    _same_run(tmp_path / "cli", tmp_path / "py")


@pytest.mark.parametrize("optimizer", ["cmaes", "nsga2"])
def test_other_optimizers_equal_the_cli(cli, tmp_path, optimizer):
    cli("tune", "--config", DEFAULT_TOML, "--set", SET, "--generations", 2, *CLI_ARGS,
        "--optimizer", optimizer, "--out", tmp_path / "cli")
    qt.tune(DEFAULT_TOML, out=tmp_path / "py", set=[SET], generations=2, quiet=True,
            optimizer=optimizer, **ARGS)
    _same_run(tmp_path / "cli", tmp_path / "py")


def test_python_callable_gives_the_same_run(tmp_path):
    p = qt.Problem(DEFAULT_TOML, set=[SET], backend="cpu")
    calls = []

    def remote(x):
        calls.append(x.shape)
        return p.evaluate(x)

    qt.tune(DEFAULT_TOML, out=tmp_path / "in", set=[SET], generations=2, quiet=True, **ARGS)
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "cb", set=[SET], generations=2, quiet=True,
                evaluate=remote, **ARGS)
    _same_run(tmp_path / "in", tmp_path / "cb", evaluator=False)
    assert calls[0] == (8, 72) and len(calls) == 3 and all(c[1] == 72 for c in calls)
    assert r.evaluator.startswith("python callable")


def test_plain_scores_from_a_callable(tmp_path):
    # A callable may return bare scores; the run goes on with them.
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=2, quiet=True,
                evaluate=lambda x: (x ** 2).sum(axis=1), **ARGS)
    assert r.reason == "max-generations" and not r.best_diverged


def test_callable_errors_are_raised_again(tmp_path):
    def broken(x):
        raise RuntimeError("evaluator host is down")

    with pytest.raises(RuntimeError, match="evaluator host is down"):
        qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=1, quiet=True,
                evaluate=broken, **ARGS)

    with pytest.raises(ValueError, match="scores has 2 rows: expected 8"):
        qt.tune(DEFAULT_TOML, out=tmp_path / "s", set=[SET], generations=1, quiet=True,
                evaluate=lambda x: np.zeros(2), **ARGS)


def test_progress_rows(tmp_path):
    rows = []
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=2,
                progress=rows.append, quiet=True, **ARGS)
    assert [h["generation"] for h in rows] == [0, 1, 2]
    assert rows[-1]["evaluations"] == r.evaluations
    assert rows[-1]["best_ever"] == r.best_score


def test_keyboard_interrupt_stops_after_the_generation_and_saves(tmp_path):
    out = tmp_path / "r"
    # Python's own SIGINT handler, whatever the test inherited: a shell that starts pytest
    # in the background ignores SIGINT, and the signal would then do nothing.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        # The time budget ends the run if the signal is lost.
        r = qt.tune(DEFAULT_TOML, out=out, set=["sim.horizon=0.2"], generations=100000,
                    quiet=True, **{**ARGS, "time_budget": 30})
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert r.reason == "interrupted" and r.interrupted, r.reason
    assert 0 <= r.generation < 100000
    assert len(history_without_timing(out)) == r.generation + 1
    # The checkpoint holds that generation: the run goes on from it.
    r2 = qt.tune(resume=out, generations=r.generation + 1, quiet=True)
    assert r2.reason == "max-generations" and r2.generation == r.generation + 1


def test_max_evaluations_alone_lifts_the_generation_limit(tmp_path):
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], max_evaluations=30, quiet=True,
                **ARGS)
    assert r.reason == "max-evaluations" and r.evaluations <= 30


def test_resolve_config_applies_the_flags():
    t = qt.resolve_config(DEFAULT_TOML, horizon=2, population=12, optimizer="nsga2")
    assert "horizon = 2.0" in t and "nsga2_population = 12" in t


# ---- errors ----


def test_out_holding_a_run(tmp_path):
    qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=0, quiet=True, **ARGS)
    with pytest.raises(ValueError, match="already holds a run"):
        qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=0, quiet=True, **ARGS)


def test_resume_with_config_refused(tmp_path):
    with pytest.raises(ValueError, match="give neither config nor out"):
        qt.tune(DEFAULT_TOML, resume=tmp_path)


def test_resume_of_no_run(tmp_path):
    with pytest.raises(ValueError, match="no run there"):
        qt.tune(resume=tmp_path)


def test_resume_changing_the_run_refused(tmp_path):
    qt.tune(DEFAULT_TOML, out=tmp_path / "r", set=[SET], generations=0, quiet=True, **ARGS)
    with pytest.raises(ValueError, match="elitism"):
        qt.tune(resume=tmp_path / "r", elitism=1, generations=2, quiet=True)


def test_unknown_keyword_named(tmp_path):
    with pytest.raises(ValueError, match="populaton"):
        qt.tune(DEFAULT_TOML, out=tmp_path / "r", populaton=4)


def test_out_needed():
    with pytest.raises(ValueError, match="out: the run directory"):
        qt.tune(DEFAULT_TOML, set=[SET], generations=0)


def test_evaluate_not_callable(tmp_path):
    with pytest.raises(ValueError, match="expected a callable"):
        qt.tune(DEFAULT_TOML, out=tmp_path / "r", evaluate=3)


def test_flags_equal_the_cli_flags(cli, tmp_path):
    p = qt.Problem(DEFAULT_TOML, set=[SET])
    gains = tmp_path / "g.toml"
    p.write_gains(p.x0 * 0.95, gains)
    cli("tune", "--config", DEFAULT_TOML, "--horizon", "0.4", "--dt", "0.004", "--gains", gains,
        "--max-evaluations", 20, "--loops", "z,psi", *CLI_ARGS, "--out", tmp_path / "cli")
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "py", horizon=0.4, dt=0.004, gains=gains,
                max_evaluations=20, loops=["z", "psi"], quiet=True, **ARGS)
    _same_run(tmp_path / "cli", tmp_path / "py")
    assert r.reason == "max-evaluations" and len(r.best) == 24


MARGINS = ["sim.dt=0.002", "sim.horizon=15.0", "requirements.margins.gain_db=1",
           "tune.margin_filter=2"]


def test_margin_filter_is_the_clis(cli, tmp_path):
    # The library's one rule: the same candidates checked, the same choice, the same files.
    flags = ["--population", 6, "--generations", 1, "--seed", 4, "--time-budget", 0,
             "--backend", "cpu"]
    cli("tune", "--config", DEFAULT_TOML, *[a for s in MARGINS for a in ("--set", s)],
        *flags, "--out", tmp_path / "cli")
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "py", set=MARGINS, quiet=True, population=6,
                generations=1, seed=4, time_budget=0, backend="cpu")
    m = r.margin_filter
    assert m is not None and m["candidates"] == 2
    assert m["met"] and m["chosen"] == 0 and m["closest"] is None
    assert len(m["checked"]) == 1 and m["checked"][0]["meets"]
    assert m["checked"][0]["genes"] == list(r.best)
    assert m["message"].startswith("margin filter: the fitness-best")
    loops = m["checked"][0]["margins"]["loops"]
    assert [l["loop"] for l in loops] == ["x", "y", "z", "phi", "theta", "psi"]
    with open(os.path.join(r.dir, "best-gains.toml")) as f:
        assert f.read().startswith("# " + m["message"])
    a, b = _summary(tmp_path / "cli"), _summary(r.dir)
    for s in (a, b):
        s.pop("evaluator")
        s["margin_filter"].pop("wall_s")
    assert a == b
    with open(os.path.join(r.dir, "summary.json")) as f:
        saved = json.load(f)["margin_filter"]
    saved.pop("wall_s")
    assert saved == {k: v for k, v in m.items() if k != "wall_s"}
    # Without a margin bound there is no filter.
    r = qt.tune(DEFAULT_TOML, out=tmp_path / "none", set=[SET], quiet=True, generations=0,
                **{k: v for k, v in ARGS.items() if k != "checkpoint_every"})
    assert r.margin_filter is None


@pytest.mark.parametrize("sets,want", [
    (["tune.margin_filter=65"], "tune.margin_filter = 65 is outside the allowed range [0, 64]"),
    (["requirements.margins.gain_db=60"],
     "requirements.margins.gain_db = 60 is outside the range tune's margin filter searches"),
])
def test_margin_filter_settings_are_checked(tmp_path, sets, want):
    with pytest.raises(ValueError, match=re.escape(want)):
        qt.tune(DEFAULT_TOML, out=tmp_path / "bad", set=[SET, *sets], quiet=True, **ARGS)
