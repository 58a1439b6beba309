"""Problem.margins: the arrays per loop, equality with `check --margins`, bad options."""

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML



@pytest.fixture(scope="module")
def problem():
    return qt.Problem(DEFAULT_TOML, set=["sim.horizon=15"], backend="cpu")


def test_margins_arrays(problem):
    m = problem.margins()
    assert m.loops == ["x", "y", "z", "phi", "theta", "psi"]
    assert m.nominal_settles
    for a in (m.gain_up, m.gain_down, m.gain_up_db, m.gain_down_db, m.delay_ms):
        assert a.shape == (6,) and a.dtype == np.float64
    assert m.gain_up_at_limit.dtype == np.bool_
    assert np.all(m.gain_up >= 1.0) and np.all(m.gain_down <= 1.0)
    np.testing.assert_allclose(m.gain_up_db, 20 * np.log10(m.gain_up), rtol=1e-12)
    assert np.all(m.delay_ms > 0) and m.control_period_ms == 2.0
    assert "settles" in m.criterion and m.simulations > 100


def test_margins_equal_the_cli(problem, cli_json):
    """The config's gains (the paper's NLPID) on the same case: `check --margins --json`."""
    m = problem.margins()
    v = cli_json("check", "--margins", "--json", "--config", str(DEFAULT_TOML), "--horizon=15")
    loops = v[1]["margins"]["loops"]
    assert [l["gain_up"] for l in loops] == list(m.gain_up)
    assert [l["delay_ms"] for l in loops] == list(m.delay_ms)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"gain_range": (1.5, 10)}, r"margins.gain_range = \[1.5, 10\] must bracket 1"),
        ({"gain_range": (0.1, 0.9)}, r"must bracket 1"),
        ({"max_delay_ms": -5}, r"margins.max_delay_ms = -5 is outside the allowed range"),
        ({"rounds": 0}, r"rounds = 0 is outside the allowed range \[1, 12\]"),
        ({"candidates": 100}, r"candidates = 100 is outside the allowed range \[1, 64\]"),
        ({"decay": 1.5}, r"margins.decay = 1.5 is outside the allowed range \(0, 1\)"),
        ({"floor": 1.5}, r"margins.floor = 1.5 is outside the allowed range \[0, 1\)"),
        ({"backend": "tpu"}, r"backend = \"tpu\": expected one of cpu, reference, gpu"),
    ],
)
def test_margins_bad_options(problem, kwargs, match):
    with pytest.raises(ValueError, match=match):
        problem.margins(**kwargs)


def test_margins_on_the_gpu_equal_the_cli(cli_json):
    """backend="gpu" flies the candidates on the WGSL kernel: `check --margins --backend gpu`."""
    import os

    p = qt.Problem(DEFAULT_TOML, set=["sim.horizon=15"], backend="cpu")
    try:
        m = p.margins(backend="gpu")
    except ValueError as e:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"no GPU adapter: {e}")
    v = cli_json(
        "check", "--margins", "--json", "--backend", "gpu", "--config", str(DEFAULT_TOML),
        "--horizon=15",
    )
    loops = v[1]["margins"]["loops"]
    assert [l["gain_up"] for l in loops] == list(m.gain_up)
    assert [l["delay_ms"] for l in loops] == list(m.delay_ms)
