"""The CLI's flags and the package's keywords resolve by the same rules: for the same settings
the resolved configuration and the first batch's scores are the CLI's, and Problem.evaluate
scores that batch as the run did."""

import csv
import os
import warnings

import numpy as np
import pytest

import quadtune as qt
from conftest import DEFAULT_TOML

SET = "sim.horizon=0.5"

# (CLI flags, the same as keywords): each case exercises one rule of the run spec.
CASES = {
    # --population lands on the chosen optimiser's key.
    "cmaes-population": (
        ["--optimizer", "cmaes", "--population", 6, "--seed", 2],
        dict(optimizer="cmaes", population=6, seed=2),
    ),
    # An evaluation budget alone lifts the generation limit; --time-budget is time_budget_s.
    "budget": (
        ["--max-evaluations", 40, "--time-budget", 0, "--seed", 5, "--population", 8],
        dict(max_evaluations=40, time_budget=0, seed=5, population=8),
    ),
    # --dt and --horizon come before --set; [tune] fields of every kind.
    "fields": (
        ["--dt", 0.002, "--horizon", 3, "--crossover", "blx", "--loops", "z,psi",
         "--scenarios", "step,circle", "--require-hurwitz", "--population", 6],
        dict(dt=0.002, horizon=3, crossover="blx", loops=["z", "psi"],
             scenarios=["step", "circle"], require_hurwitz=True, population=6),
    ),
    # NSGA-II with its population key and a mutation operator.
    "nsga2": (
        ["--optimizer", "nsga2", "--population", 8, "--mutation", "gaussian"],
        dict(optimizer="nsga2", population=8, mutation="gaussian"),
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_resolved_configuration_equals_the_cli(cli, case):
    flags, keywords = CASES[case]
    want = cli("tune", "--config", DEFAULT_TOML, "--set", SET, *flags, "--dump-config").stdout
    assert qt.resolve_config(DEFAULT_TOML, set=[SET], **keywords) == want


def test_gains_file_and_adapters_resolve_alike(cli, tmp_path):
    p = qt.Problem(DEFAULT_TOML, set=[SET], backend="reference")
    g = tmp_path / "g.toml"
    p.write_gains(np.clip(p.x0 * 1.01, p.bounds[:, 0], p.bounds[:, 1]), g)
    want = cli("tune", "--config", DEFAULT_TOML, "--gains", g, "--backend", "gpu",
               "--adapters", "all", "--dump-config").stdout
    got = qt.resolve_config(DEFAULT_TOML, gains=g, backend="gpu", adapters="all")
    assert got == want and 'adapters = "all"' in got


def test_rule_errors_are_the_clis(cli):
    cases = [
        (["--optimizer", "cmaes", "--population", 6, "--cmaes-population", 7],
         dict(optimizer="cmaes", population=6, cmaes_population=7)),
        (["--backend", "cpu", "--adapters", "all"], dict(backend="cpu", adapters="all")),
        (["--population", 1], dict(population=1)),
    ]
    for flags, keywords in cases:
        r = cli("tune", "--config", DEFAULT_TOML, *flags, "--dump-config", check=False)
        assert r.returncode != 0
        with pytest.raises(ValueError) as e:
            qt.resolve_config(DEFAULT_TOML, **keywords)
        # The same library message, whichever front end gave the settings.
        assert str(e.value) in r.stderr, (str(e.value), r.stderr)


def _population(d):
    with open(os.path.join(d, "population.csv")) as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("optimizer", ["ga", "cmaes", "nsga2"])
def test_first_batch_scores_equal_the_cli(cli, tmp_path, optimizer):
    flags = ["--optimizer", optimizer, "--population", 8, "--seed", 11, "--generations", 0,
             "--backend", "cpu", "--time-budget", 0]
    cli("tune", "--config", DEFAULT_TOML, "--set", SET, *flags, "--out", tmp_path / "cli")
    qt.tune(DEFAULT_TOML, set=[SET], out=tmp_path / "py", quiet=True, optimizer=optimizer,
            population=8, seed=11, generations=0, backend="cpu", time_budget=0)
    for name in ("config.toml", "population.csv"):
        with open(tmp_path / "cli" / name) as a, open(tmp_path / "py" / name) as b:
            assert a.read() == b.read(), name
    # Problem.evaluate on the run's configuration scores the batch as the run did.
    rows = _population(tmp_path / "py")
    with open(tmp_path / "py" / "config.toml") as f:
        p = qt.Problem(f.read())
    x = np.array([[float(r[n]) for n in p.gene_names] for r in rows])
    e = p.evaluate(x)
    assert list(e.score) == [float(r["opi"]) for r in rows]
    assert [bool(v) for v in e.diverged] == [r["diverged"] == "true" for r in rows]


def test_name_lists_are_the_clis(cli):
    help_text = " ".join(cli("tune", "--help").stdout.split())
    for what, flag in [("optimizer", "--optimizer"), ("backend", "--backend"),
                       ("crossover", "--crossover"), ("mutation", "--mutation")]:
        names = qt._quadtune.CHOICES[what]
        assert f"[possible values: {', '.join(names)}]" in help_text, (what, names)
    from quadtune.__main__ import parser

    sub = parser()._subparsers._group_actions[0].choices["tune"]
    by_flag = {a.option_strings[-1]: a for a in sub._actions if a.option_strings}
    assert list(by_flag["--optimizer"].choices) == qt._quadtune.CHOICES["optimizer"]
    assert list(by_flag["--backend"].choices) == qt._quadtune.CHOICES["backend"]


def test_auto_on_the_cpu_is_said_as_the_cli_says_it(cli, capsys, tmp_path):
    # The library returns the reason; each front end tells it (Problem keeps it).
    fell_back = " -- " in qt.Problem(set=[SET], backend="auto").backend_reason
    r = cli("simulate", "--backend", "auto", "--horizon", 0.5)
    cli_notes = [l for l in r.stderr.splitlines() if "is using the CPU evaluator" in l]
    assert len(cli_notes) == (1 if fell_back else 0), r.stderr
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        qt.simulate(backend="auto", horizon=0.5)
    notes = [str(x.message) for x in w if issubclass(x.category, RuntimeWarning)]
    assert ["note: " + n for n in notes] == cli_notes
    capsys.readouterr()
    qt.tune(set=[SET], out=tmp_path / "r", backend="auto", population=4, generations=0,
            time_budget=0, seed=1)
    err = capsys.readouterr().err
    assert [l for l in err.splitlines() if "is using the CPU evaluator" in l] == cli_notes


def test_keyword_values_become_toml_values():
    lit = qt._quadtune.toml_literal
    assert lit(True, "k") == "true" and lit(np.bool_(False), "k") == "false"
    assert lit(np.int64(3), "k") == "3" and lit(1.5, "k") == "1.5"
    assert lit(float("nan"), "k") == "nan" and lit(float("-inf"), "k") == "-inf"
    assert lit("ab", "k") == '"ab"' and lit('a"b', "k") == "'a\"b'"  # a literal string
    assert lit([1, "x", 2.5], "k") == '[1, "x", 2.5]'
    with pytest.raises(ValueError, match=r"k = 10{30}: outside TOML's integer range"):
        lit(10**30, "k")
    with pytest.raises(ValueError, match=r"^k = .*: expected a bool, number, string or list"):
        lit(object(), "k")


def test_gpu_adapters_are_honoured_as_the_cli_does(cli, tmp_path):
    # More adapters than any machine has: each front end refuses with the library's words.
    r = cli("tune", "--set", SET, "--backend", "gpu", "--adapters", 64, "--population", 4,
            "--generations", 0, "--out", tmp_path / "cli", check=False)
    assert r.returncode != 0
    sets = [SET, 'gpu.adapters="64"']
    for run in [
        lambda: qt.Problem(set=sets, backend="gpu"),
        lambda: qt.simulate(set=sets[1:], backend="gpu", horizon=0.5),
        lambda: qt.tune(set=[SET], backend="gpu", adapters=64, population=4, generations=0,
                        out=tmp_path / "py", quiet=True),
    ]:
        with pytest.raises(ValueError) as e:
            run()
        assert "gpu.adapters" in str(e.value) and str(e.value) in r.stderr, (e.value, r.stderr)
