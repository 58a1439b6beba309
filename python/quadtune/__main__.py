"""``python -m quadtune tune``: a tuning run, in-process or on a Ray cluster.

::

    python -m quadtune tune --config configs/default.toml --out runs/r --seed 3
    python -m quadtune tune --ray auto --num-actors 8 --out runs/r      # on a cluster
    python -m quadtune tune --ray auto --num-actors 8 --resume runs/r   # after a lost head

The run directory and its checkpoints are those of ``quadtune-gpu tune`` (and of
:func:`quadtune.tune`) for the same flags; ``--resume DIR`` continues from the last
checkpoint, in-process or through Ray alike. It prints the run directory on stdout.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from typing import List, Optional

from . import _quadtune
from .tune import resolve_config, tune

_OPTIMIZERS = tuple(_quadtune.CHOICES["optimizer"])
_BACKENDS = tuple(_quadtune.CHOICES["backend"])


def _int_at_least(flag: str, lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected an integer >= {lo}")
        if v < lo:
            raise argparse.ArgumentTypeError(f"{flag} {v}: expected an integer >= {lo}")
        return v

    return parse


def _converted(flag: str, convert, what: str):
    # Only the conversion: the library owns the range, and names the field in its error.
    def parse(text: str):
        try:
            return convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {what}")

    return parse


def _integer(flag: str):
    return _converted(flag, int, "an integer")


def _number(flag: str):
    return _converted(flag, float, "a number")


def _number_at_least(flag: str, lo: float, strict: bool = False):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = float("nan")
        if not (v > lo if strict else v >= lo) or v != v or v in (float("inf"),):
            raise argparse.ArgumentTypeError(
                f"{flag} {text!r}: expected a number {'>' if strict else '>='} {lo:g}"
            )
        return v

    return parse


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadtune",
        description="Tune the NLPID controllers (the run directory of quadtune-gpu tune), "
        "in-process or with the population split among Ray actors.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    t = sub.add_parser(
        "tune",
        help="a tuning run (in-process, or on Ray with --ray)",
        description="A tuning run writing the run directory of quadtune-gpu tune; with --ray "
        "each generation is scored by Ray actors.",
    )
    g = t.add_argument_group("the run")
    g.add_argument("-c", "--config", help="TOML configuration (default: configs/default.toml)")
    g.add_argument("--vehicle", metavar="NAME|FILE",
                   help="a vehicle preset (paper, crazyflie, 450) or vehicle file laid over "
                   "the configuration (before --set)")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config field (repeatable)")
    g.add_argument("-o", "--out", help="run directory (default: runs/tune-YYYYMMDD-HHMMSS, UTC)")
    g.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    g.add_argument("--seed", type=_integer("--seed"), help="tune.seed")
    g.add_argument("--optimizer", choices=_OPTIMIZERS, help="tune.optimizer")
    g.add_argument("-p", "--population", type=_integer("--population"),
                   help="individuals per generation of the chosen optimiser")
    g.add_argument("-g", "--generations", type=_integer("--generations"),
                   help="generations after the initial population (tune.generations)")
    g.add_argument("--max-evaluations", type=_integer("--max-evaluations"),
                   metavar="N", help="simulations for the whole run, 0 for none")
    g.add_argument("--time-budget", type=_number("--time-budget"),
                   metavar="SECONDS", help="wall-clock budget, 0 for none (tune.time_budget_s)")
    g.add_argument("--checkpoint-every", type=_integer("--checkpoint-every"),
                   metavar="N", help="checkpoint every N generations (tune.checkpoint_every)")
    g.add_argument("--horizon", type=_number("--horizon"),
                   help="simulated time, s (sim.horizon)")
    g.add_argument("--dt", type=_number("--dt"),
                   help="integration step, s (sim.dt)")
    g.add_argument("--backend", choices=_BACKENDS,
                   help="evaluator (tune.backend); on Ray, each actor's")
    g.add_argument("--cpu-threads", type=_integer("--cpu-threads"),
                   help="CPU evaluator threads (tune.cpu_threads); on Ray, per actor "
                   "(default: --num-cpus-per-actor)")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    r = t.add_argument_group("Ray")
    r.add_argument("--ray", metavar="auto|local|ADDRESS",
                   help="score on Ray: auto joins the running cluster (ray start --head), "
                   "local starts Ray on this machine, ADDRESS joins that head (host:port)")
    r.add_argument("--num-actors", type=_int_at_least("--num-actors", 1),
                   help="actors (default: one per --num-cpus-per-actor CPUs, or per "
                   "--num-gpus-per-actor GPUs, of the cluster)")
    r.add_argument("--num-cpus-per-actor", type=_number_at_least("--num-cpus-per-actor", 0),
                   help="CPUs Ray reserves per actor (default 1)")
    r.add_argument("--num-gpus-per-actor", type=_number_at_least("--num-gpus-per-actor", 0),
                   help="GPUs Ray reserves per actor (default 0)")
    r.add_argument("--max-restarts", type=_int_at_least("--max-restarts", -1),
                   help="restarts of a lost actor, -1 for no limit (default 3)")
    r.add_argument("--timeout", type=_number_at_least("--timeout", 0, strict=True),
                   metavar="SECONDS",
                   help="the longest one generation may take on the actors (default 600)")
    return p


# The Ray flags and their defaults.
_RAY_ONLY = {"num_actors": None, "num_cpus_per_actor": 1, "num_gpus_per_actor": 0,
             "max_restarts": 3, "timeout": 600.0}


def _flags(a: argparse.Namespace) -> dict:
    kw = {}
    for name in ("vehicle", "seed", "optimizer", "population", "generations", "max_evaluations",
                 "time_budget", "checkpoint_every", "horizon", "dt", "backend", "cpu_threads"):
        v = getattr(a, name)
        if v is not None:
            kw[name] = v
    return kw


def _default_out() -> str:
    now = datetime.datetime.now(datetime.timezone.utc)
    return os.path.join("runs", now.strftime("tune-%Y%m%d-%H%M%S"))


def _tune(a: argparse.Namespace, p: argparse.ArgumentParser) -> int:
    if a.ray is None:
        given = [f"--{n.replace('_', '-')}" for n in _RAY_ONLY if getattr(a, n) is not None]
        if given:
            p.error(f"{', '.join(given)} need --ray (auto, local or a cluster address)")
    if a.ray is not None and not a.ray.strip():
        p.error("--ray: expected auto, local or a cluster address (host:port)")
    kw = _flags(a)
    out = a.out or (None if a.resume else _default_out())
    evaluate = None
    try:
        if a.ray is not None:
            evaluate = _ray_evaluator(a, kw, out)
        r = tune(
            a.config,
            out=out,
            resume=a.resume,
            set=a.set,
            quiet=a.quiet,
            evaluate=evaluate,
            **kw,
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Ctrl-C while the actors held a generation (in-process, the run stops after the
        # generation and saves instead).
        d = a.resume or out
        print("\ninterrupted", file=sys.stderr)
        if d and os.path.isfile(os.path.join(d, "checkpoint.bin")):
            print(f"the last checkpoint is in {d}: continue with --resume {d}", file=sys.stderr)
        return 130
    except Exception as e:
        from .ray import RayEvaluationError

        if not isinstance(e, RayEvaluationError):
            raise
        d = a.resume or out
        print(f"error: {e}", file=sys.stderr)
        if d and os.path.isfile(os.path.join(d, "checkpoint.bin")):
            print(f"the last checkpoint is in {d}: continue with --resume {d}", file=sys.stderr)
        return 1
    finally:
        if evaluate is not None:
            evaluate.close()
    best = r.best_score
    print(
        f"stopped at generation {r.generation}: {r.reason_text}; best score {best!r} "
        f"(OPI {r.best_opi!r}){' (diverged)' if r.best_diverged else ''} after "
        f"{r.evaluations} simulations, {r.elapsed_s:.1f} s",
        file=sys.stderr,
    )
    if r.margin_filter is not None:
        m = r.margin_filter
        print(
            f"{m['message']} ({len(m['checked'])} of {m['candidates']} candidates checked, "
            f"{m['simulations']} runs, {m['wall_s']:.1f} s)",
            file=sys.stderr,
        )
    print(r.dir)
    return 130 if r.interrupted else 0


def _ray_evaluator(a: argparse.Namespace, kw: dict, out: Optional[str]):
    try:
        import ray
    except ImportError:
        raise ValueError("--ray needs Ray installed: pip install ray")
    from .ray import RayEvaluator

    # The configuration the run will have (a resumed run's config.toml with the flags).
    toml = resolve_config(a.config, set=a.set, out=out, resume=a.resume, **kw)
    if not ray.is_initialized():
        target = a.ray.strip()
        try:
            if target == "local":
                # Not ray.init()'s default: it would join whatever cluster a stale
                # /tmp/ray/ray_current_cluster names.
                ray.init(address="local", include_dashboard=False)
            else:
                ray.init(address=target)
        except Exception as e:
            raise ValueError(
                f"--ray {target}: cannot join the cluster ({e}); start one with "
                "`ray start --head`, or give its address: --ray HOST:PORT"
            ) from e
    opt = {n: getattr(a, n) if getattr(a, n) is not None else d for n, d in _RAY_ONLY.items()}
    return RayEvaluator(
        toml,
        num_actors=opt["num_actors"],
        num_cpus_per_actor=opt["num_cpus_per_actor"],
        num_gpus_per_actor=opt["num_gpus_per_actor"],
        backend=None,
        cpu_threads=a.cpu_threads,
        max_restarts=opt["max_restarts"],
        timeout_s=opt["timeout"],
    )


def main(argv: Optional[List[str]] = None) -> int:
    p = parser()
    a = p.parse_args(argv)
    if a.command == "tune":
        return _tune(a, p)
    p.error(f"unknown command {a.command!r}")  # pragma: no cover - argparse refuses first
    return 2


if __name__ == "__main__":
    sys.exit(main())
