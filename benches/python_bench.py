#!/usr/bin/env python3
"""The Python binding's cost, measured beside the CLI in the same run.

1. `Problem.evaluate` at populations 256 .. 65536 against `quadtune-gpu bench` (the
   evaluator alone): the same case (configs/default.toml's step, --horizon), the same
   backend (--backend, default cpu: the f32 lanes), the same population (the config's
   gains, each k and mu scaled by a factor in [0.8, 1.2] on bench's golden-ratio sequence,
   clipped into the tuner's bounds). Each size is timed --repeats times (once above
   4096), alternating the two, after an untimed warm-up; the best of each is kept. The binding's overhead is
   (python - bench) / bench. Since that difference drowns in the noise of a busy machine,
   both are also timed on runs of one step (sim.horizon = sim.dt), where the binding's
   work (checking and copying the genes, building the result arrays) is what remains:
   binding = python_1step - bench_1step, reported against the full evaluation.
2. pycma driving `Problem.evaluate` to --evals evaluations on the default case against the
   in-process CMA-ES (`quadtune-gpu tune --optimizer cmaes --max-evaluations N`, both from
   a blank start), wall time of each (pycma: [0, 1]^n mapped onto the bounds, sigma0 0.25, its default population 16,
   as the Rust CMA-ES).

Run it on a quiet machine (nothing else building):
    pip install ./python cma && cargo build --release
    python benches/python_bench.py                  # both parts, about 4 minutes on 2 cores
    python benches/python_bench.py --sizes 256,4096 --evals 0 --json
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

# numpy's OpenBLAS threads spin between BLAS calls (pycma makes one per generation) and take
# the cores the evaluator's threads need: one BLAS thread, unless the caller chose otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import quadtune as qt  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "default.toml"


def bench_population(problem, n):
    # bench's population: every k and mu (the first 9 of each loop's 12) scaled by
    # 0.8 + 0.4 u, u = frac((k * 72 + i) * 0.61803398875), here in gene space.
    x0 = problem.x0
    k = np.arange(n)[:, None]
    i = np.arange(x0.size)[None, :]
    u = np.modf((k * 72 + i) * 0.618_033_988_75)[0]
    scale = np.where(i % 12 < 9, 0.8 + 0.4 * u, 1.0)
    b = problem.bounds
    return np.clip(x0 * scale, b[:, 0], b[:, 1])


def cli_bench(exe, n, horizon, backend):
    out = subprocess.run(
        [exe, "bench", "--config", CONFIG, "--horizon", str(horizon), "--sizes", str(n),
         "--backends", backend, "--modes", "zoh", "--host-sizes", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    rows = [r for r in json.loads(out)["rows"] if r["seconds"] is not None]
    return rows[0]["seconds"]


def timed(p, x):
    t0 = time.perf_counter()
    r = p.evaluate(x)
    return time.perf_counter() - t0, r


def part1(exe, sizes, horizon, backend, repeats):
    p = qt.Problem(CONFIG, set=[f"sim.horizon={horizon!r}"], backend=backend)
    dt = float(qt.resolve_config(CONFIG).split("\ndt = ")[1].split()[0])
    one = qt.Problem(CONFIG, set=[f"sim.horizon={dt!r}"], backend=backend)
    rows = []
    for n in sizes:
        x = bench_population(p, n)
        p.evaluate(x[: min(n, 64)])  # warm-up
        py, cli, py1, cli1 = [], [], [], []
        for _ in range(repeats if n <= 4096 else 1):
            cli.append(cli_bench(exe, n, horizon, backend))
            t, r = timed(p, x)
            py.append(t)
        for _ in range(5):
            cli1.append(cli_bench(exe, n, dt, backend))
            py1.append(timed(one, x)[0])
        binding = max(min(py1) - min(cli1), 0.0)
        row = {
            "population": n,
            "python_s": min(py),
            "bench_s": min(cli),
            "overhead": min(py) / min(cli) - 1.0,
            "python_1step_s": min(py1),
            "bench_1step_s": min(cli1),
            "binding_s": binding,
            "binding_share": binding / min(cli),
            "python_evals_per_s": n / min(py),
            "diverged": int(r.diverged.sum()),
        }
        rows.append(row)
        print(f"  N {n:>6}: Problem.evaluate {row['python_s']:.4f} s, bench {row['bench_s']:.4f} s "
              f"({100 * row['overhead']:+.2f} %); one step: {row['python_1step_s'] * 1e3:.2f} ms "
              f"vs {row['bench_1step_s'] * 1e3:.2f} ms, binding {100 * row['binding_share']:.3f} % "
              "of the evaluation", file=sys.stderr)
    return {"backend": p.backend, "horizon_s": horizon, "rows": rows}


def part2(exe, evals, seed, backend):
    import cma

    p = qt.Problem(CONFIG, backend=backend)
    lo, hi = p.bounds[:, 0], p.bounds[:, 1]
    es = cma.CMAEvolutionStrategy(np.full(p.n_genes, 0.5), 0.25,
                                  {"bounds": [0.0, 1.0], "seed": seed, "verbose": -9})
    t0 = time.perf_counter()
    done, best = 0, np.inf
    while done < evals:
        if es.stop():
            es = cma.CMAEvolutionStrategy(
                np.full(p.n_genes, 0.5), 0.25,
                {"bounds": [0.0, 1.0], "seed": seed + done, "verbose": -9,
                 "popsize": 2 * es.popsize})
        u = np.array(es.ask())
        s = p.evaluate(lo + np.clip(u, 0, 1) * (hi - lo)).score
        es.tell(list(u), s.tolist())
        done += len(u)
        best = min(best, float(s.min()))
    py_wall = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run(
            [exe, "tune", "--config", CONFIG, "--optimizer", "cmaes", "--max-evaluations",
             str(evals), "--time-budget", "0", "--seed", str(seed), "--backend", backend,
             "--set", "tune.include_config_gains=false",
             "--out", os.path.join(d, "run")],
            check=True, capture_output=True, text=True,
        )
        rust_wall = time.perf_counter() - t0
        with open(os.path.join(d, "run", "summary.json")) as f:
            s = json.load(f)
    out = {
        "evaluations": evals,
        "pycma_wall_s": py_wall,
        "pycma_evaluations": done,
        "pycma_best_score": best,
        "rust_cmaes_wall_s": rust_wall,
        "rust_cmaes_evaluations": s["evaluations"],
        "rust_cmaes_best_score": s["best_score"],
        "ratio": py_wall / rust_wall,
    }
    print(f"  pycma + Problem.evaluate: {done} evaluations in {py_wall:.2f} s (best {best:.6f}); "
          f"quadtune-gpu --optimizer cmaes: {s['evaluations']} in {rust_wall:.2f} s "
          f"(best {s['best_score']:.6f}); ratio {out['ratio']:.2f}", file=sys.stderr)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="256,1024,4096,16384,65536")
    ap.add_argument("--horizon", type=float, default=15.0,
                    help="part 1's simulated time, s (default 15: the tuning case's)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--evals", type=int, default=10000, help="part 2's budget (0: skip)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    exe = os.environ.get("QUADTUNE_BIN", str(ROOT / "target" / "release" / "quadtune-gpu"))
    env_xdg = os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.mkdtemp())
    os.chmod(env_xdg, 0o700)
    sizes = [int(s) for s in a.sizes.split(",") if s.strip()]
    load = os.getloadavg()
    print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"({os.cpu_count()} CPUs)", file=sys.stderr)
    result = {"load_before": load, "evaluate": part1(exe, sizes, a.horizon, a.backend, a.repeats)}
    if a.evals > 0:
        result["cmaes"] = part2(exe, a.evals, a.seed, a.backend)
    result["load_after"] = os.getloadavg()
    if a.json:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
