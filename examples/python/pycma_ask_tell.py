#!/usr/bin/env python3
"""pycma's ask/tell loop over `quadtune.Problem.evaluate`: every generation is one call
(the whole population at once, the GIL released while the Rust evaluator runs).

The search runs on [0, 1]^n mapped linearly onto the problem's bounds (as the Rust
CMA-ES does), sigma0 = 0.25, pycma's BoundTransform on [0, 1].

    pip install ./python cma
    python examples/python/pycma_ask_tell.py --evals 2000
    QUADTUNE_EXAMPLE_EVALS=200 python examples/python/pycma_ask_tell.py --horizon 2

Prints the best score, its OPI and the wall time; --gains FILE writes the best controller
as a gains file (score it with `quadtune-gpu simulate --gains FILE`).
"""

import argparse
import os
import time

# numpy's OpenBLAS threads spin between BLAS calls (pycma makes one per generation) and take
# the cores the evaluator's threads need: one BLAS thread, unless the caller chose otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cma  # noqa: E402
import numpy as np  # noqa: E402

import quadtune as qt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", type=int,
                    default=int(os.environ.get("QUADTUNE_EXAMPLE_EVALS", "2000")),
                    help="evaluation budget (env QUADTUNE_EXAMPLE_EVALS; default 2000)")
    ap.add_argument("--horizon", type=float, default=None,
                    help="simulated time per run, s (default: the config's, 15 s)")
    ap.add_argument("--config", default=None, help="config file (default: the built-in one)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--backend", default=None, help="auto | gpu | cpu | reference")
    ap.add_argument("--gains", default=None, help="write the best gains here")
    a = ap.parse_args()
    if a.evals < 1:
        ap.error(f"--evals must be at least 1, got {a.evals}")

    sets = [] if a.horizon is None else [f"sim.horizon={a.horizon!r}"]
    problem = qt.Problem(a.config, set=sets, backend=a.backend)
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    print(f"{problem}\n{problem.backend_reason}")

    es = cma.CMAEvolutionStrategy(
        np.full(problem.n_genes, 0.5),
        0.25,
        {"bounds": [0.0, 1.0], "seed": a.seed, "verbose": -9, "maxfevals": a.evals},
    )
    t0 = time.perf_counter()
    evals = 0
    best = (np.inf, None)
    while not es.stop() and evals < a.evals:
        u = np.array(es.ask())
        x = lo + np.clip(u, 0.0, 1.0) * (hi - lo)
        r = problem.evaluate(x)
        es.tell(list(u), r.score.tolist())
        evals += len(u)
        i = int(np.argmin(r.score))
        if r.score[i] < best[0]:
            best = (float(r.score[i]), x[i])
    wall = time.perf_counter() - t0
    score, x = best
    r = problem.evaluate(x)
    print(f"pycma: {evals} evaluations in {wall:.2f} s ({evals / wall:.0f}/s): "
          f"best score {score:.6f} (OPI {float(r.opi):.6f}, diverged {bool(r.diverged)})")
    if a.gains:
        problem.write_gains(x, a.gains)
        print(f"wrote {a.gains}")


if __name__ == "__main__":
    main()
