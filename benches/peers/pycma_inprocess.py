#!/usr/bin/env python3
"""pycma over `quadtune.Problem.evaluate`: the yardstick of the tuning-quality benchmark.

The same case and objective as `cargo run --release --example tuning_quality` (its default
`QT_TQ_OBJECTIVE=paper`: eq. 19's OPI alone on configs/default.toml, 72 genes, 15 s step at
dt = 2 ms, the f32 lanes) and the same normalisation as the built-in CMA-ES: x in [0, 1]^72
mapped linearly onto the bounds, mean 0.5, sigma0 0.25, pycma's default BoundTransform on
[0, 1] and population 16, IPOP restarts (population doubled) when pycma stops itself. One
in-process batch evaluation per generation, so a seed takes seconds rather than the minutes
of `pycma_peer.py`'s process per individual.

    pip install ./python cma
    python benches/peers/pycma_inprocess.py --seeds 1-7 --budgets 2000,5000,10000,20000

Prints the best OPI at each budget per seed, then the median [min-max] over the seeds.
"""

import argparse
import os
import pathlib
import statistics
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import quadtune as qt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def seeds_arg(s):
    try:
        if "-" in s:
            a, b = (int(v) for v in s.split("-", 1))
            out = list(range(a, b + 1))
        else:
            out = [int(v) for v in s.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds must be A-B or A,B,C, got {s!r}")
    if not out or min(out) < 0:
        raise argparse.ArgumentTypeError(f"--seeds must name seeds >= 0, got {s!r}")
    return out


def budgets_arg(s):
    try:
        out = sorted({int(v) for v in s.split(",")})
    except ValueError:
        raise argparse.ArgumentTypeError(f"--budgets must be integers, got {s!r}")
    if not out or out[0] < 1:
        raise argparse.ArgumentTypeError(f"--budgets entries must be >= 1, got {s!r}")
    return out


def run(problem, seed, budgets):
    import cma

    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    n = problem.n_genes

    def strategy(popsize, s):
        opts = {"bounds": [0.0, 1.0], "seed": s, "verbose": -9}
        if popsize:
            opts["popsize"] = popsize
        return cma.CMAEvolutionStrategy(np.full(n, 0.5), 0.25, opts)

    es = strategy(None, seed)
    done, best, readings = 0, np.inf, []
    while done < budgets[-1]:
        if es.stop():
            es = strategy(2 * es.popsize, seed + done)
        u = np.array(es.ask())
        if done + len(u) > budgets[-1]:
            break
        s = problem.evaluate(lo + np.clip(u, 0.0, 1.0) * (hi - lo)).score
        es.tell(list(u), s.tolist())
        done += len(u)
        best = min(best, float(s.min()))
        while len(readings) < len(budgets) and done + es.popsize > budgets[len(readings)]:
            readings.append(best)
    readings += [best] * (len(budgets) - len(readings))
    return readings


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("1-7"))
    ap.add_argument("--budgets", type=budgets_arg, default=budgets_arg("2000,10000"))
    ap.add_argument("--backend", default="cpu", choices=["cpu", "reference", "gpu", "auto"])
    a = ap.parse_args()
    problem = qt.Problem(str(ROOT / "configs" / "default.toml"), backend=a.backend,
                         set=['tune.objective="paper"'])
    per_budget = [[] for _ in a.budgets]
    for seed in a.seeds:
        r = run(problem, seed, a.budgets)
        for k, v in enumerate(r):
            per_budget[k].append(v)
        print(f"pycma seed {seed}: " + ", ".join(f"{b}: {v:.4f}" for b, v in zip(a.budgets, r)),
              file=sys.stderr)
    print("| optimiser | " + " | ".join(str(b) for b in a.budgets) + " |")
    print("|---|" + "---:|" * len(a.budgets))
    cells = [f"{statistics.median(v):.3f} [{min(v):.3f}-{max(v):.3f}]" for v in per_budget]
    print(f"| pycma {qt_cma_version()} | " + " | ".join(cells) + " |")


def qt_cma_version():
    import cma

    return cma.__version__.split()[0]


if __name__ == "__main__":
    main()
