"""The requirements objective from Python: the characteristics of Evaluation and
simulate(), the violation they give, and tuning to a specification through Optimizer."""

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML, SHORT

SPEC = SHORT + ["tune.objective=requirements", "requirements.x.max_error=0.9",
                "requirements.z.overshoot_pct=40"]


@pytest.fixture(scope="module")
def problem():
    return qt.Problem(DEFAULT_TOML, set=SPEC, backend="cpu")


def _batch(p, n=6, seed=1):
    rng = np.random.default_rng(seed)
    b = p.bounds
    x0 = p.x0
    x = x0 + 0.2 * rng.standard_normal((n, p.n_genes)) * (b[:, 1] - b[:, 0])
    x[0] = x0
    return np.clip(x, b[:, 0], b[:, 1])


def test_characteristics_have_one_column_per_axis(problem):
    e = problem.evaluate(_batch(problem))
    n, s = 6, problem.n_instances
    for k in ("overshoot_pct", "undershoot_pct", "settling_s", "rise_s", "final_error",
              "max_error", "rms_error"):
        assert getattr(e, k).shape == (n, 4), k
        assert getattr(e, "instance_" + k).shape == (n, s, 4), k
    assert e.max_control.shape == (n, 6) and e.instance_max_control.shape == (n, s, 6)
    assert e.saturated_fraction.shape == (n,)
    assert e.feasible.dtype == np.bool_
    # One instance: the worst over the instances is the instance's own.
    assert np.array_equal(e.max_error, e.instance_max_error[:, 0, :])
    assert np.all(e.max_error[~e.diverged] >= 0.0)


def test_the_violation_is_the_sum_of_normalised_excesses(problem):
    e = problem.evaluate(_batch(problem, n=8, seed=2))
    want = (np.maximum(e.max_error[:, 0] / 0.9 - 1.0, 0.0)
            + np.maximum(e.overshoot_pct[:, 2] / 40.0 - 1.0, 0.0))
    ok = ~e.diverged
    assert ok.sum() >= 2
    assert np.allclose(e.infeasibility[ok], want[ok], rtol=1e-12, atol=1e-12)
    assert np.array_equal(e.feasible[ok], want[ok] == 0.0)


def test_other_objectives_have_no_infeasibility():
    p = qt.Problem(DEFAULT_TOML, set=SHORT, backend="cpu")
    e = p.evaluate(_batch(p, n=3))
    assert np.all(e.infeasibility == 0.0)
    assert e.overshoot_pct.shape == (3, 4)


def test_an_optimizer_ranks_feasible_first(problem):
    o = qt.Optimizer("ga", problem, seed=3, population=8)
    told = []
    for _ in range(3):
        x = o.ask()
        e = problem.evaluate(x)
        told.append((x, e))
        o.tell(e)
    best_x, _ = o.best
    least = min(float(np.min(e.infeasibility[~e.diverged])) for _, e in told)
    assert np.isclose(float(problem.evaluate(best_x).infeasibility), least, rtol=1e-9, atol=0)


def test_cmaes_tunes_to_the_specification(tmp_path):
    r = qt.tune(DEFAULT_TOML, set=SPEC, optimizer="cmaes", max_evaluations=200, seed=2,
                backend="cpu", time_budget=0, out=tmp_path / "run", quiet=True)
    import json
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["objective"] == "requirements"
    req = s["requirements"]
    assert set(req) >= {"feasible", "best_violation", "feasible_fraction", "unmet", "results"}
    assert req["feasible"] == (req["best_violation"] == 0.0)
    assert {(x["axis"], x["key"]) for x in req["results"]} == {("x", "max_error"),
                                                             ("z", "overshoot_pct")}


def test_a_bad_bound_is_a_value_error():
    with pytest.raises(ValueError, match=r"requirements\.x\.overshoot_pct = -1 .*\(0, inf\)"):
        qt.Problem(DEFAULT_TOML, set=SHORT + ["requirements.x.overshoot_pct=-1"])


def test_simulate_returns_the_characteristics():
    t = qt.simulate(config=DEFAULT_TOML, horizon=2.0)
    c = t.characteristics
    assert c["overshoot_pct"].shape == (6,)
    assert np.isfinite(c["max_error"][0]) and np.isnan(c["max_error"][3])
    assert c["max_error"][0] == t.summary["axes"]["x"]["max_error"]
    # z settles within the 2 s; x does not (null in the summary, NaN in the array).
    assert c["settling_s"][2] == t.summary["axes"]["z"]["settling_s"] > 0.0
    assert t.summary["axes"]["x"]["settling_s"] is None and np.isnan(c["settling_s"][0])
    np.testing.assert_array_equal(c["settle_s"], c["settling_s"])
