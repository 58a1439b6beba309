#!/usr/bin/env python3
"""pycma on quadtune's default tuning case: the peer of `examples/tuning_quality.rs`.

pip's `cma` package minimises the OPI (eq. 19) of the default case (configs/default.toml:
NLPID, 72 genes, the built-in bounds, 15 s step at dt = 2 ms) with the normalisation the Rust
CMA-ES uses: x in [0, 1]^72 mapped linearly onto the bounds, mean at the centre (0.5),
sigma0 = 0.25 (of each bound's width), pycma's default BoundaryHandler (BoundTransform) on
[0, 1], the default population 4 + floor(3 ln 72) = 16. When pycma stops itself before the
budget it restarts with the population doubled (IPOP, as the Rust CMA-ES does;
--no-restarts turns this off).

The objective is the Rust one, one process per individual: each individual's gains are
written to a TOML file and scored by
    target/release/quadtune-gpu simulate --config configs/default.toml --gains FILE --json
        --backend cpu
(the tuner's f32 lane evaluator; `opi` includes the divergence penalty). --jobs processes run
at once. The gene names and bounds come from genes.csv of a one-generation tuning run.

Prints the best OPI after each --budgets entry and the wall time to reach it; --json prints
one object. Setup:
    python3 -m venv /tmp/cmaenv && /tmp/cmaenv/bin/pip install cma numpy
    cargo build --release
    /tmp/cmaenv/bin/python benches/peers/pycma_peer.py --seed 1 --budgets 2000,10000
"""

import argparse
import concurrent.futures as cf
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def positive_int(name):
    def parse(s):
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a positive integer, got {s!r}")
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be at least 1, got {v}")
        return v

    return parse


def budgets_arg(s):
    out = []
    for part in s.split(","):
        out.append(positive_int("--budgets entry")(part.strip()))
    return sorted(set(out))


def genes_of_default_case(binary, config, workdir):
    """(names, lo, hi) from genes.csv of a tuning run that stops after its first generation."""
    out = os.path.join(workdir, "genes-run")
    subprocess.run(
        [binary, "--config", config, "--optimizer", "cmaes", "--generations", "0",
         "--time-budget", "0", "--backend", "cpu", "--out", out],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    names, lo, hi = [], [], []
    with open(os.path.join(out, "genes.csv")) as f:
        for row in csv.DictReader(f):
            names.append(row["gene"])
            lo.append(float(row["lo"]))
            hi.append(float(row["hi"]))
    return names, lo, hi


def gains_toml(names, values):
    """A gains file: `controller = "nlpid"` and one table per loop (gene names are loop.param)."""
    loops = {}
    for n, v in zip(names, values):
        lp, param = n.split(".", 1)
        loops.setdefault(lp, []).append((param, v))
    s = 'controller = "nlpid"\n'
    for lp, params in loops.items():
        s += f"\n[{lp}]\n" + "".join(f"{p} = {float(v)!r}\n" for p, v in params)
    return s


class Objective:
    def __init__(self, binary, config, names, lo, hi, workdir, jobs):
        self.binary, self.config, self.names = binary, config, names
        self.lo, self.hi, self.workdir = lo, hi, workdir
        self.pool = cf.ThreadPoolExecutor(max_workers=jobs)
        self.count = 0

    def to_genes(self, x):
        # pycma's BoundTransform keeps x in [0, 1]; the clamp only guards rounding.
        return [l + min(max(float(xi), 0.0), 1.0) * (h - l) for xi, l, h in zip(x, self.lo, self.hi)]

    def one(self, k, x):
        path = os.path.join(self.workdir, f"ind-{k % 64}.toml")
        with open(path, "w") as f:
            f.write(gains_toml(self.names, self.to_genes(x)))
        r = subprocess.run(
            [self.binary, "simulate", "--config", self.config, "--gains", path, "--json",
             "--backend", "cpu"],
            capture_output=True, text=True, cwd=ROOT)
        if r.returncode != 0:
            raise RuntimeError(f"simulate failed on {path}: {r.stderr.strip()}")
        opi = json.loads(r.stdout)["opi"]
        return opi if opi is not None and math.isfinite(opi) else 1e12

    def batch(self, xs):
        ks = range(self.count, self.count + len(xs))
        self.count += len(xs)
        # Files are per slot of 64; a batch larger than that would overwrite its own files.
        out = []
        for i in range(0, len(xs), 64):
            out += list(self.pool.map(self.one, ks[i:i + 64], xs[i:i + 64]))
        return out


def run(args):
    import cma
    import numpy as np

    binary = os.path.join(ROOT, "target", "release", "quadtune-gpu")
    if not os.path.exists(binary):
        sys.exit(f"{binary} is missing: run `cargo build --release` first")
    with tempfile.TemporaryDirectory(prefix="pycma-peer-") as work:
        names, lo, hi = genes_of_default_case(binary, args.config, work)
        n = len(names)
        obj = Objective(binary, args.config, names, lo, hi, work, args.jobs)
        budget = args.budgets[-1]
        readings, best, restarts = {}, math.inf, []
        popsize = None
        t0 = time.perf_counter()
        pending = list(args.budgets)
        restart = 0
        while obj.count < budget:
            opts = {
                "bounds": [0.0, 1.0],
                "BoundaryHandler": cma.BoundTransform,
                "seed": args.seed * 1000 + restart,
                "verbose": -9,
                "maxfevals": budget - obj.count,
            }
            if popsize is not None:
                opts["popsize"] = popsize
            # The first start is at the centre; IPOP restarts at a uniform point of the box,
            # as the Rust CMA-ES does.
            x0 = [0.5] * n if restart == 0 else list(np.random.default_rng(
                args.seed * 1000 + restart).uniform(0.0, 1.0, n))
            es = cma.CMAEvolutionStrategy(x0, args.sigma0, opts)
            while not es.stop():
                xs = es.ask()
                # Never pass the budget: stop before a batch that could (as the Rust runs).
                if obj.count + len(xs) > budget:
                    break
                f = obj.batch([list(x) for x in xs])
                es.tell(xs, f)
                best = min(best, min(f))
                while pending and obj.count + len(xs) > pending[0]:
                    readings[pending[0]] = (best, time.perf_counter() - t0, obj.count)
                    # Progress on stderr, so that a run cut short still leaves its readings.
                    print(f"seed {args.seed}: budget {pending[0]}: best OPI {best:.6f} after "
                          f"{obj.count} evaluations, {readings[pending[0]][1]:.1f} s",
                          file=sys.stderr, flush=True)
                    pending.pop(0)
            stop = {k: v for k, v in es.stop().items()}
            restarts.append({"popsize": es.popsize, "evaluations": obj.count,
                             "stop": sorted(stop)})
            if obj.count + es.popsize * 2 > budget or args.no_restarts:
                break
            popsize = es.popsize * 2
            restart += 1
        for b in pending:
            readings[b] = (best, time.perf_counter() - t0, obj.count)
        wall = time.perf_counter() - t0
    return {
        "peer": "pycma",
        "cma_version": cma.__version__,
        "seed": args.seed,
        "jobs": args.jobs,
        "genes": n,
        "sigma0": args.sigma0,
        "evaluations": obj.count,
        "wall_s": wall,
        "restarts": restarts,
        "readings": [{"budget": b, "best_opi": readings[b][0], "time_s": readings[b][1],
                      "evaluations_used": readings[b][2]} for b in args.budgets],
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=positive_int("--seed"), default=1)
    p.add_argument("--budgets", type=budgets_arg, default=[2000, 10000],
                   help="evaluations at which to read the best OPI (default 2000,10000)")
    p.add_argument("--jobs", type=positive_int("--jobs"), default=os.cpu_count() or 1,
                   help="simulate processes at once (default: the CPU count)")
    p.add_argument("--sigma0", type=float, default=0.25,
                   help="initial step in [0, 1]-coordinates (default 0.25)")
    p.add_argument("--config", default="configs/default.toml")
    p.add_argument("--no-restarts", action="store_true", help="one CMA-ES run, no IPOP")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    if not (0.0 < args.sigma0 <= 1.0):
        p.error(f"--sigma0 must be in (0, 1], got {args.sigma0}")
    r = run(args)
    if args.json:
        print(json.dumps(r, indent=2))
    else:
        for x in r["readings"]:
            print(f"seed {r['seed']}: best OPI {x['best_opi']:.4f} after "
                  f"{x['evaluations_used']} evaluations (budget {x['budget']}), "
                  f"{x['time_s']:.1f} s")
        print(f"wall {r['wall_s']:.1f} s, {r['evaluations']} evaluations, "
              f"{len(r['restarts'])} start(s), pycma {r['cma_version']}, {r['jobs']} jobs")


if __name__ == "__main__":
    main()
