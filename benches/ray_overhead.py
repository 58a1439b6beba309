#!/usr/bin/env python3
"""Ray's cost per generation: one batch scored in-process against the same batch split
among Ray actors on the same machine, in the same run.

For each population size, a batch of genomes (the config's gains, each gene moved by a
uniform factor in [0.8, 1.2] with a fixed seed, clipped into the bounds) is scored by
`Problem.evaluate` (every core) and by `RayEvaluator(num_actors=A, cpu_threads=1)`,
alternating the two --repeats times after an untimed warm-up of each; the best time of
each is kept. Overhead = (ray - in_process) / in_process. It also prints the bytes a
generation ships: the genomes out, the result arrays back.

Run it on a quiet machine (nothing else building), after `pip install ./python ray`:
    python benches/ray_overhead.py                          # 4096 at 15 s, 65536 at 1 s
    python benches/ray_overhead.py --sizes 4096 --horizon 15 --json
"""

import argparse
import json
import os
import platform
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import quadtune as qt  # noqa: E402
from quadtune.ray import RayEvaluator  # noqa: E402


def batch(problem, n, seed=1):
    rng = np.random.default_rng(seed)
    lo, hi = problem.bounds[:, 0], problem.bounds[:, 1]
    x = problem.x0 * rng.uniform(0.8, 1.2, size=(n, len(lo)))
    return np.clip(x, lo, hi)


def best_of(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def result_bytes(r):
    return sum(np.asarray(v).nbytes for v in vars(r).values())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="4096,65536")
    ap.add_argument("--horizon", default="15,1",
                    help="sim.horizon per size, s (one value for all, or one per size)")
    ap.add_argument("--actors", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    horizons = [float(h) for h in a.horizon.split(",")]
    if len(horizons) == 1:
        horizons *= len(sizes)
    if len(horizons) != len(sizes):
        sys.exit("--horizon: give one value, or one per --sizes entry")

    import ray
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    rows = []
    for n, h in zip(sizes, horizons):
        sets = [f"sim.horizon={h}"]
        problem = qt.Problem(set=sets, backend=a.backend)
        x = batch(problem, n)
        with RayEvaluator(set=sets, num_actors=a.actors, backend=a.backend,
                          cpu_threads=1) as ev:
            problem.evaluate(x)
            ev.evaluate(x)  # warm-up; also the first throughput measurement
            local, remote = [], []
            for _ in range(a.repeats):
                local.append(best_of(lambda: problem.evaluate(x), 1))
                remote.append(best_of(lambda: ev.evaluate(x), 1))
            r = problem.evaluate(x)
            same = all(np.array_equal(getattr(r, f), getattr(ev.evaluate(x), f))
                       for f in ("score", "opi", "itae", "usqr"))
        rows.append({
            "population": n, "horizon_s": h, "actors": a.actors,
            "in_process_s": min(local), "ray_s": min(remote),
            "overhead_pct": 100.0 * (min(remote) - min(local)) / min(local),
            "genomes_out_bytes": int(x.nbytes), "results_back_bytes": int(result_bytes(r)),
            "same_results": bool(same),
        })
    ray.shutdown()
    machine = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
               "backend": a.backend}
    if a.json:
        print(json.dumps({"machine": machine, "rows": rows}, indent=2))
        return
    print(f"# {machine}")
    print("| population | horizon | in-process | Ray, %d actors | overhead | out | back | same |"
          % a.actors)
    print("|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        print(f"| {r['population']} | {r['horizon_s']:g} s | {r['in_process_s']:.3f} s "
              f"| {r['ray_s']:.3f} s | {r['overhead_pct']:+.1f} % "
              f"| {r['genomes_out_bytes'] / 1e6:.2f} MB | {r['results_back_bytes'] / 1e3:.0f} kB "
              f"| {r['same_results']} |")


if __name__ == "__main__":
    main()
