"""simulate: the f64 run and its figures equal `quadtune-gpu simulate --json / --csv`."""

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML, PAPER_TOML


def test_default_equals_cli_json(cli_json):
    t = qt.simulate(horizon=3)
    assert t.summary == cli_json("simulate", "--horizon", "3", "--json")
    assert t.summary["costs_from"] == "reference (cpu f64)"


def test_trace_equals_cli_csv(cli, tmp_path):
    csv = tmp_path / "t.csv"
    cli("simulate", "--horizon", "0.5", "--scenario", "circle", "--csv", csv)
    cols = np.genfromtxt(csv, delimiter=",", names=True)
    t = qt.simulate(scenario="circle", horizon=0.5)
    mine = t.columns()
    assert list(mine) == list(cols.dtype.names)
    for name in cols.dtype.names:
        assert np.array_equal(mine[name], cols[name]), name


def test_shapes_and_names():
    t = qt.simulate(horizon=0.5, dt=0.01)
    n = len(t.time)
    assert n == 51 and t.time.dtype == np.float64
    assert t.state.shape == (n, 12) and t.reference.shape == (n, 6)
    assert t.control.shape == (n, 6) and t.error.shape == (n, 6)
    assert len(t.state_names) == 12 and t.state_names[0] == "x"
    assert t.itae.shape == (6,) and isinstance(t.opi, float)
    assert t.time[-1] == pytest.approx(0.5)


def test_gene_vector_and_gains_file(cli_json, tmp_path):
    p = qt.Problem(DEFAULT_TOML, set=["sim.horizon=1.0"])
    x = p.x0.copy()
    x[0] *= 0.5
    t = qt.simulate(x, config=DEFAULT_TOML, horizon=1)
    assert t.summary != qt.simulate(config=DEFAULT_TOML, horizon=1).summary
    # The same controller as a gains file (the paper's [gains] with x.k11 halved).
    block = PAPER_TOML.read_text().split("[gains]\n", 1)[1].split("\n\n")[0]
    assert "k11 = 1.51," in block
    gains = tmp_path / "g.toml"
    gains.write_text(block.replace("k11 = 1.51,", f"k11 = {float(x[0])!r},", 1) + "\n")
    j = cli_json("simulate", "--config", DEFAULT_TOML, "--horizon", "1", "--gains", gains, "--json")
    assert t.summary == j
    assert qt.simulate(gains, config=DEFAULT_TOML, horizon=1).summary == j
    assert np.array_equal(p.genes_of(gains), x)
    assert p.simulate(x).summary == j


def test_cpu_backend_costs_equal_cli(cli_json):
    t = qt.simulate(horizon=2, backend="cpu")
    assert t.summary == cli_json("simulate", "--horizon", "2", "--json", "--backend", "cpu")
    assert t.summary["costs_from"].startswith("cpu lanes")


def test_unknown_scenario():
    with pytest.raises(ValueError, match=r"scenario = \"spiral\": expected one of step, "):
        qt.simulate(scenario="spiral")


def test_scenario_set_refused():
    with pytest.raises(ValueError, match=r"\[scenarios\] set"):
        qt.simulate(config=PAPER_TOML.parent / "robust.toml")


def test_gene_vector_checked():
    with pytest.raises(ValueError, match="expected 72"):
        qt.simulate(np.zeros(5))
    with pytest.raises(ValueError, match="gains has shape"):
        qt.simulate(np.zeros((2, 72)))


def test_bad_dt():
    with pytest.raises(ValueError, match=r"sim\.dt"):
        qt.simulate(dt=0)


def test_unknown_backend():
    with pytest.raises(ValueError, match="expected one of"):
        qt.simulate(backend="fast")


def test_gains_file_of_genes_scores_as_the_genes(cli_json, tmp_path):
    p = qt.Problem(DEFAULT_TOML, set=["sim.horizon=1.0", 'tune.loops=["z"]'])
    x = p.x0 * 0.9
    f = tmp_path / "g.toml"
    p.write_gains(x, f)
    assert 'controller = "nlpid"' in p.gains_toml(x)
    assert np.array_equal(p.genes_of(f), x)
    j = cli_json("simulate", "--config", DEFAULT_TOML, "--horizon", "1", "--gains", f, "--json")
    assert p.simulate(x).summary == j
    with pytest.raises(ValueError, match="outside its bounds"):
        p.gains_toml(p.bounds[:, 1] + 1)
