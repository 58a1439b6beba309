#!/usr/bin/env python3
"""Optuna over `quadtune.Problem.evaluate`, a batch of trials per call: ask K trials, score
them in one evaluation, tell each its score.

    pip install ./python optuna
    python examples/python/optuna_batch.py --trials 200 --batch 32
    QUADTUNE_EXAMPLE_EVALS=64 python examples/python/optuna_batch.py --loops z

Tunes the loops given (--loops; the others keep the config's gains) with Optuna's TPE
sampler on each gene's bounds, and prints the best score beside the config's gains'.
"""

import argparse
import os
import time

# numpy's OpenBLAS threads spin between BLAS calls (pycma makes one per generation) and take
# the cores the evaluator's threads need: one BLAS thread, unless the caller chose otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import optuna  # noqa: E402

import quadtune as qt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int,
                    default=int(os.environ.get("QUADTUNE_EXAMPLE_EVALS", "256")),
                    help="trials in all (env QUADTUNE_EXAMPLE_EVALS; default 256)")
    ap.add_argument("--batch", type=int, default=32, help="trials per evaluation call")
    ap.add_argument("--loops", default="z", help="loops to tune, e.g. z or x,y (default z)")
    ap.add_argument("--horizon", type=float, default=5.0, help="simulated time, s (default 5)")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    if a.trials < 1 or a.batch < 1:
        ap.error("--trials and --batch must be at least 1")

    loops = [s.strip() for s in a.loops.split(",") if s.strip()]
    problem = qt.Problem(set={"sim.horizon": a.horizon, "tune.loops": loops})
    names, bounds = problem.gene_names, problem.bounds
    print(f"{problem}\n{problem.backend_reason}")

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=a.seed))
    # Start from the config's gains, as the Rust tuner does.
    study.enqueue_trial(dict(zip(names, map(float, problem.x0))))
    t0 = time.perf_counter()
    done = 0
    while done < a.trials:
        k = min(a.batch, a.trials - done)
        trials = [study.ask() for _ in range(k)]
        x = np.array([[t.suggest_float(n, lo, hi) for n, (lo, hi) in zip(names, bounds)]
                      for t in trials])
        scores = problem.evaluate(x).score
        for t, s in zip(trials, scores):
            study.tell(t, float(s))
        done += k
    wall = time.perf_counter() - t0
    x0 = float(problem.evaluate(problem.x0).score)
    print(f"optuna TPE: {done} trials in {wall:.2f} s: best score {study.best_value:.6f} "
          f"(the config's gains: {x0:.6f})")


if __name__ == "__main__":
    main()
