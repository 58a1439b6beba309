#!/usr/bin/env python3
"""Whether two tuned controllers lie in one basin: controller A's score with whole loops
(every subset of one to three of the six) taken from controller B, best first.

If no swap of up to three loops brings A near B, the two differ by a coordinated setting
of four or more loops, and a search that settled at A will not reach B by moving loops one
at a time (docs/design/tuning-quality.md, "Two basins").

    pip install ./python
    python examples/python/loop_swap.py runA/best-gains.toml runB/best-gains.toml
    python examples/python/loop_swap.py A.toml B.toml --horizon 2 --top 5

The problem is configs/default.toml scored by eq. 19 alone (`tune.objective = "paper"`),
the CPU lanes; --horizon shortens its step test.
"""

import argparse
import itertools

import numpy as np

import quadtune as qt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="gains file of controller A (e.g. a run's best-gains.toml)")
    ap.add_argument("b", help="gains file of controller B, whose loops are swapped into A")
    ap.add_argument("--horizon", type=float, default=None, help="step test length, s")
    ap.add_argument("--top", type=int, default=8, help="swaps to print (default 8)")
    args = ap.parse_args()
    if args.top < 1:
        raise SystemExit(f"--top = {args.top} must be at least 1")

    overrides = {"tune.objective": "paper"}
    if args.horizon is not None:
        overrides["sim.horizon"] = args.horizon
    problem = qt.Problem(set=overrides, backend="cpu")
    a, b = problem.genes_of(args.a), problem.genes_of(args.b)
    # Gene names are "loop.gain" (x.k11, theta.alpha3, ...).
    loops = list(dict.fromkeys(name.split(".")[0] for name in problem.gene_names))
    genes_of_loop = [
        [i for i, name in enumerate(problem.gene_names) if name.split(".")[0] == loop]
        for loop in loops
    ]

    names, rows = [], []
    for k in (1, 2, 3):
        for subset in itertools.combinations(range(len(loops)), k):
            x = a.copy()
            for q in subset:
                x[genes_of_loop[q]] = b[genes_of_loop[q]]
            names.append("+".join(loops[q] for q in subset))
            rows.append(x)
    scores = problem(np.array(rows))
    base = problem(np.array([a, b]))
    print(f"A {base[0]:.4f}   B {base[1]:.4f}   ({len(rows)} swaps of 1-3 loops)")
    for i in np.argsort(scores)[: args.top]:
        print(f"  A with B's {names[i]:<18} {scores[i]:.4f}")


if __name__ == "__main__":
    main()
