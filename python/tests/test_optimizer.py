"""Optimizer: the CLI's points for the same seed, state round trip, errors."""

import csv
import pickle

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML

SET = ["sim.horizon=0.5"]


@pytest.fixture(scope="module")
def problem():
    return qt.Problem(DEFAULT_TOML, set=SET, backend="cpu")


def _population_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    body = rows[1:]
    return (
        np.array([[float(v) for v in r[3:]] for r in body]),
        np.array([float(r[1]) for r in body]),
        np.array([r[2] == "true" for r in body]),
    )


def _sorted(x, s, d):
    # population.csv's order: not diverged first, then by score (stable).
    idx = sorted(range(len(s)), key=lambda i: (bool(d[i]), s[i]))
    return x[idx], s[idx], d[idx]


@pytest.mark.parametrize(
    "kind,population,settings",
    [
        ("ga", 10, {}),
        ("cmaes", 6, {}),
        ("cmaes", 6, {"cmaes_step_size": "per-block"}),
        ("nsga2", 8, {}),
    ],
)
def test_points_equal_the_cli_run(cli, problem, tmp_path, kind, population, settings):
    gens = 3
    out = tmp_path / "run"
    extra = [a for k, v in settings.items() for a in ("--set", f'tune.{k}="{v}"')]
    cli(
        "tune", "--config", DEFAULT_TOML, "--set", SET[0], "--optimizer", kind,
        "--population", population, "--generations", gens, "--seed", 7,
        "--time-budget", 0, "--backend", "cpu", "--out", out, *extra,
    )
    o = qt.Optimizer(kind, problem, seed=7, population=population, **settings)
    for _ in range(gens + 1):
        o.tell(problem.evaluate(o.ask()))
    x, s, d = _sorted(*o.population())
    cx, cs, cd = _population_csv(out / "population.csv")
    assert np.array_equal(x, cx)
    assert np.array_equal(s, cs)
    assert np.array_equal(d, cd)
    with open(out / "history.csv") as f:
        hist = list(csv.DictReader(f))
    assert len(hist) == gens + 1
    assert o.best[1] == min(float(h["best"]) for h in hist)


def test_ga_elites_are_known_and_keep_their_scores(problem):
    o = qt.Optimizer("ga", problem, seed=3, population=8, elitism=2)
    x = o.ask()
    mask, vals = o.known()
    assert not mask.any() and np.isnan(vals).all()
    r = problem.evaluate(x)
    o.tell(r)
    x1 = o.ask()
    mask, vals = o.known()
    assert mask.sum() >= 2
    # The known rows' scores are those already told; what is told for them is ignored.
    scores = problem.evaluate(x1).score
    garbage = scores.copy()
    garbage[mask] = np.nan
    twin = qt.Optimizer.from_state(o.state())
    o.tell(scores)
    twin.tell(garbage)
    assert np.array_equal(o.ask(), twin.ask())
    assert o.evaluations == 8 + (8 - mask.sum())


@pytest.mark.parametrize("kind", ["ga", "cmaes", "nsga2"])
def test_a_nan_score_never_becomes_the_best(kind):
    o = qt.Optimizer(kind, np.array([[-1.0, 1.0]] * 3), seed=2, population=6)
    x = o.ask()
    o.tell(np.full(len(x), np.nan))
    assert o.best is None and o.best_diverged is None
    # Until a batch holds a finite score (a GA's next batch may be all known NaN rows).
    for _ in range(5):
        x = o.ask()
        mask, known = o.known()
        objectives = np.column_stack([(x ** 2).sum(axis=1), np.abs(x - 0.5).sum(axis=1)])
        o.tell(objectives)
        # The rows whose score is known keep it.
        scores = np.where(mask, known, objectives.sum(axis=1))
        if np.isfinite(scores).any():
            break
        assert o.best is None
    i = int(np.nanargmin(scores))
    assert o.best[1] == scores[i] and np.array_equal(o.best[0], x[i])
    assert o.best_diverged is False
    first = o.best
    x = o.ask()
    o.tell(np.full((len(x), 2), np.nan))
    assert o.best[1] == first[1] and np.array_equal(o.best[0], first[0])


@pytest.mark.parametrize("kind", ["ga", "cmaes", "nsga2"])
def test_state_round_trip(problem, kind):
    o = qt.Optimizer(kind, problem, seed=11, population=6)
    for _ in range(2):
        o.tell(problem.evaluate(o.ask()))
    saved = o.state()
    assert isinstance(saved, bytes)
    r = qt.Optimizer.from_state(saved)
    assert r.kind == kind and r.generations == 2 and r.config_toml == o.config_toml
    assert r.best[1] == o.best[1] and np.array_equal(r.best[0], o.best[0])
    for _ in range(2):
        a, b = o.ask(), r.ask()
        assert np.array_equal(a, b)
        s = problem.evaluate(a)
        o.tell(s)
        r.tell(s)
    assert np.array_equal(o.population()[0], r.population()[0])
    # A pending batch travels too, and so does a pickle.
    x = o.ask()
    p = pickle.loads(pickle.dumps(o))
    p.tell(problem.evaluate(x))
    o.tell(problem.evaluate(x))
    assert np.array_equal(o.ask(), p.ask())


def test_bounds_only_on_a_sphere():
    b = np.array([[-1.0, 1.0]] * 4)
    o = qt.Optimizer("cmaes", b, seed=1, population=8, names=["a", "b", "c", "d"])
    assert o.gene_names == ["a", "b", "c", "d"]
    first = None
    for _ in range(40):
        x = o.ask()
        assert x.shape == (8, 4)
        assert np.all((x >= -1) & (x <= 1))
        f = ((x - 0.3) ** 2).sum(axis=1)
        o.tell(f)
        first = f.min() if first is None else first
    best, score = o.best
    assert score < 1e-3 < first
    assert np.allclose(best, 0.3, atol=0.05)


def test_nsga2_takes_objectives():
    b = np.array([[0.0, 1.0]] * 3)
    o = qt.Optimizer("nsga2", b, seed=2, population=8)
    x = o.ask()
    with pytest.raises(ValueError, match="nsga2 needs two objectives"):
        o.tell(x.sum(axis=1))
    o.tell(np.stack([x[:, 0], 1 - x[:, 0] + x[:, 1]], axis=1))
    assert o.generations == 1


def test_settings_reach_the_optimizer(problem):
    o = qt.Optimizer("ga", problem, seed=1, population=6, mutation="gaussian", mutation_sigma=0.05)
    assert 'mutation = "gaussian"' in o.config_toml and "mutation_sigma = 0.05" in o.config_toml
    assert "population = 6" in o.config_toml


# ---- errors ----


def test_unknown_kind(problem):
    with pytest.raises(ValueError, match=r'kind = "pso": expected one of ga, cmaes, nsga2'):
        qt.Optimizer("pso", problem)


def test_unknown_setting_named(problem):
    with pytest.raises(ValueError, match="mutaton_rate"):
        qt.Optimizer("ga", problem, mutaton_rate=0.1)


def test_cmaes_step_size_reaches_the_optimizer(problem):
    # The same seed, one step size per block against one shared: the same first batch,
    # different points once the step sizes have adapted.
    runs = []
    for step_size in ("shared", "per-block"):
        o = qt.Optimizer("cmaes", problem, seed=3, population=6, cmaes_step_size=step_size)
        batches = []
        for _ in range(3):
            x = o.ask()
            batches.append(x)
            o.tell(problem.evaluate(x))
        runs.append(batches)
    assert np.array_equal(runs[0][0], runs[1][0])
    assert not np.array_equal(runs[0][2], runs[1][2])
    with pytest.raises(ValueError, match="cmaes_step_size"):
        qt.Optimizer("cmaes", problem, cmaes_step_size="per-gene")


def test_cmaes_stall_restart_range_named(problem):
    o = qt.Optimizer("cmaes", problem, seed=3, population=6, cmaes_stall_restart=0.07)
    o.tell(problem.evaluate(o.ask()))
    with pytest.raises(ValueError, match=r"tune\.cmaes_stall_restart = 1.5 .*\[0, 1\)"):
        qt.Optimizer("cmaes", problem, cmaes_stall_restart=1.5)


def test_setting_out_of_range_named(problem):
    with pytest.raises(ValueError, match=r"tune\.mutation_rate = 2 is outside the allowed range"):
        qt.Optimizer("ga", problem, mutation_rate=2.0)


def test_gene_changing_setting_refused(problem):
    with pytest.raises(ValueError, match="give them to the Problem"):
        qt.Optimizer("ga", problem, loops=["z"])


def test_order_of_calls(problem):
    o = qt.Optimizer("ga", problem, seed=1, population=4)
    with pytest.raises(ValueError, match="call ask"):
        o.tell(np.zeros(4))
    o.ask()
    with pytest.raises(ValueError, match="ask\\(\\) called twice"):
        o.ask()
    with pytest.raises(ValueError, match="scores has 3 rows: expected 4"):
        o.tell(np.zeros(3))
    with pytest.raises(ValueError, match="scores have shape"):
        o.tell(np.zeros((4, 3)))


def test_bad_bounds():
    with pytest.raises(ValueError, match=r"expected \(n, 2\)"):
        qt.Optimizer("ga", np.zeros(3))
    with pytest.raises(ValueError, match="lo = 1 > hi = 0"):
        qt.Optimizer("ga", np.array([[1.0, 0.0]]))
    with pytest.raises(ValueError, match="names has 1 entries for 2 genes"):
        qt.Optimizer("ga", np.array([[0.0, 1.0]] * 2), names=["a"])


def test_bad_state():
    with pytest.raises(ValueError, match="bad magic"):
        qt.Optimizer.from_state(b"nonsense")
    o = qt.Optimizer("ga", np.array([[0.0, 1.0]] * 2), seed=1, population=4)
    with pytest.raises(ValueError, match="corrupt Optimizer state"):
        qt.Optimizer.from_state(o.state()[:20])


def test_optimizer_setting_is_the_kind(problem):
    with pytest.raises(ValueError, match="give it as the kind argument"):
        qt.Optimizer("ga", problem, optimizer="cmaes")


def test_population_given_twice(problem):
    with pytest.raises(ValueError, match="both set tune.cmaes_population"):
        qt.Optimizer("cmaes", problem, population=8, cmaes_population=10)
