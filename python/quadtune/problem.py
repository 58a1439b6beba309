"""`Problem`: the tuner's scored problem, numpy in, costs out."""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import Optional, Sequence

import numpy as np

from . import _quadtune
from ._util import ConfigLike, SetLike, as_batch, config_source, overrides, vehicle_arg


@dataclass(frozen=True)
class Evaluation:
    """The scores of a batch of N individuals over S scenario instances (arrays only).

    For a single (n,) row the leading N axis is dropped.

    Attributes:
        score: (N,) the score the tuner minimises (the aggregate OPI, plus the flyable
            objective's oscillation penalty).
        opi: (N,) eq. 19's OPI aggregated over the instances (``tune.aggregate``).
        objectives: (N, 2) J1 and J2 of eq. 19, aggregated like the score (NaN for an
            individual that was not simulated or whose score is not finite).
        itae, usqr: (N, 6) per-axis ITAE and USQR (x, y, z, phi, theta, psi), aggregated
            over the instances.
        diverged: (N,) whether any run diverged (or the individual was rejected).
        violation: (N,) the flyable objective's oscillation penalty (0 under ``paper``).
        instance_opi: (N, S) the OPI of every instance.
        instance_itae, instance_usqr: (N, S, 6) per instance and axis.
        instance_diverged: (N, S).
        infeasibility: (N,) the ``[requirements]`` violation under
            ``tune.objective = "requirements"`` (the sum of each bound's
            max(value / bound - 1, 0); 0 under the other objectives).
        feasible: (N,) not diverged and ``infeasibility`` 0.
        overshoot_pct, undershoot_pct, settling_s, rise_s, final_error, max_error,
            rms_error: (N, 4) the step-response characteristics of x, y, z and psi
            (docs/guide.md), the largest over the instances (NaN for a step figure where no
            instance steps the axis or the backend measures none; inf for a time never
            reached).
        instance_overshoot_pct, ..., instance_rms_error: (N, S, 4) per instance.
        max_control: (N, 6) the largest |U| per loop; instance_max_control: (N, S, 6).
        saturated_fraction: (N,) the largest share of samples with a rotor at a limit;
            instance_saturated_fraction: (N, S).
    """

    score: np.ndarray
    opi: np.ndarray
    objectives: np.ndarray
    itae: np.ndarray
    usqr: np.ndarray
    diverged: np.ndarray
    violation: np.ndarray
    instance_opi: np.ndarray
    instance_itae: np.ndarray
    instance_usqr: np.ndarray
    instance_diverged: np.ndarray
    infeasibility: np.ndarray
    feasible: np.ndarray
    overshoot_pct: np.ndarray
    undershoot_pct: np.ndarray
    settling_s: np.ndarray
    rise_s: np.ndarray
    final_error: np.ndarray
    max_error: np.ndarray
    rms_error: np.ndarray
    max_control: np.ndarray
    saturated_fraction: np.ndarray
    instance_overshoot_pct: np.ndarray
    instance_undershoot_pct: np.ndarray
    instance_settling_s: np.ndarray
    instance_rise_s: np.ndarray
    instance_final_error: np.ndarray
    instance_max_error: np.ndarray
    instance_rms_error: np.ndarray
    instance_max_control: np.ndarray
    instance_saturated_fraction: np.ndarray

    @property
    def j1(self) -> np.ndarray:
        return self.objectives[..., 0]

    @property
    def j2(self) -> np.ndarray:
        return self.objectives[..., 1]

    def __len__(self) -> int:
        return int(np.shape(self.score)[0]) if np.ndim(self.score) else 1


@dataclass(frozen=True)
class Margins:
    """The gain and delay margins by simulation of one controller, per loop (arrays of six,
    in ``loops`` order: x, y, z, phi, theta, psi); see :meth:`Problem.margins`.

    Attributes:
        gain_up, gain_down: the largest and smallest multiplier on the loop's control output
            for which the step case still settles (>= 1 and <= 1).
        gain_up_db, gain_down_db: 20 log10 of each.
        delay_ms: the longest extra delay on the loop's output that still settles, ms.
        gain_up_at_limit, gain_down_at_limit, delay_at_limit: whether each is the end of the
            searched range (the margin is at least that).
        nominal_settles: whether the unperturbed loop settles (if not, 1, 1 and 0 ms).
        criterion: "still settles", in words.
        control_period_ms: the controller period a delay counts.
        simulations: runs flown.
    """

    loops: list
    gain_up: np.ndarray
    gain_down: np.ndarray
    gain_up_db: np.ndarray
    gain_down_db: np.ndarray
    delay_ms: np.ndarray
    gain_up_at_limit: np.ndarray
    gain_down_at_limit: np.ndarray
    delay_at_limit: np.ndarray
    nominal_settles: bool
    criterion: str
    control_period_ms: float
    simulations: int


class Problem:
    """The tuning problem of a configuration, scored in-process.

    Args:
        config: a path (of a file that exists), TOML text, or None for the built-in
            ``configs/default.toml`` (as ``quadtune-gpu tune``).
        set: dotted overrides like ``--set``: ``["sim.horizon=2", "tune.loops=['z']"]``
            or ``{"sim.horizon": 2.0}``.
        backend: ``auto``, ``gpu``, ``cpu`` or ``reference``; None takes ``tune.backend``
            (``auto`` unless the config says otherwise).
        vehicle: a preset (``paper``, ``crazyflie``, ``450``) or the path of a vehicle file,
            laid over the configuration before ``set`` (as ``--vehicle``).

    The CPU evaluators use every core. numpy's OpenBLAS threads spin for a while after
    each BLAS call (an optimiser such as pycma makes some every generation) and then take
    those cores: set ``OPENBLAS_NUM_THREADS=1`` before numpy is imported when an
    optimiser's linear algebra runs between evaluations.
    """

    def __init__(
        self,
        config: ConfigLike = None,
        *,
        set: SetLike = None,
        backend: Optional[str] = None,
        vehicle: Optional[str] = None,
    ) -> None:
        path, text = config_source(config)
        self._p = _quadtune.Problem(
            path, text, overrides(set), backend, vehicle_arg(vehicle)
        )
        self._backend = backend

    def __reduce__(self):
        # Rebuilt from the resolved configuration (e.g. in another process or a Ray actor);
        # the evaluator is made anew there.
        return (_rebuild, (self.config_toml, self._backend))

    @property
    def gene_names(self) -> list:
        """The tuned genes, ``loop.param`` (e.g. ``x.k11``)."""
        return self._p.gene_names

    @property
    def n_genes(self) -> int:
        return len(self._p.gene_names)

    @property
    def bounds(self) -> np.ndarray:
        """(n, 2) float64 array of [lo, hi] rows."""
        return self._p.bounds

    @property
    def x0(self) -> np.ndarray:
        """The configuration's [gains] as a gene vector."""
        return self._p.x0

    @property
    def n_instances(self) -> int:
        """Scenario instances each individual is scored on."""
        return self._p.n_instances

    @property
    def runs_per_individual(self) -> int:
        """Simulations per individual (instances, plus the flyable still-air probe when
        every instance is disturbed)."""
        return self._p.runs_per_individual

    @property
    def backend(self) -> str:
        """The evaluator in use (backend and device)."""
        return self._p.backend

    @property
    def backend_reason(self) -> str:
        """Why that evaluator, as ``quadtune-gpu info`` says it."""
        return self._p.backend_reason

    @property
    def config_toml(self) -> str:
        """The resolved configuration as TOML."""
        return self._p.config_toml

    def genes_of(self, gains_file: "str | os.PathLike[str]") -> np.ndarray:
        """The gene vector of a gains file (e.g. a run's ``best-gains.toml``)."""
        return np.asarray(self._p.genes_of_file(os.fspath(gains_file)), dtype=np.float64)

    def gains_toml(self, x) -> str:
        """The gains file of a gene vector (the config's gains with the tuned genes set),
        as ``best-gains.toml`` holds them: ``quadtune-gpu simulate --gains FILE`` scores it."""
        a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
        if a.ndim != 1:
            raise ValueError(f"x has shape {a.shape}: expected one gene vector ({self.n_genes},)")
        return self._p.gains_toml(a)

    def write_gains(self, x, path: "str | os.PathLike[str]") -> None:
        """Writes :meth:`gains_toml` to a file."""
        text = self.gains_toml(x)
        with open(path, "w") as f:
            f.write(text)

    def export(
        self,
        x=None,
        lang: str = "c",
        *,
        out: "str | os.PathLike[str]",
        precision: str = "double",
    ) -> list:
        """Writes the controller of a gene vector (None: the config's gains) as source code
        for the vehicle, as ``quadtune-gpu export`` does: ``lang="c"`` writes
        ``qt_controller.h`` and ``qt_controller.c`` (C99) into the directory ``out``, in
        ``precision`` ``"double"`` or ``"float"``, under this problem's configuration (its
        reading, rotor limits and control period ``sim.dt``). Returns the paths written.

        Raises:
            ValueError: an unknown language or precision, a bad gene vector, or a reading
                with no fixed-step form (``reading.control_update = "every-stage"``).
        """
        a = self.x0 if x is None else np.asarray(x, dtype=np.float64)
        a = np.ascontiguousarray(a, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"x has shape {a.shape}: expected one gene vector ({self.n_genes},)")
        return self._p.export(a, lang, os.fspath(out), precision)

    def evaluate(self, x) -> Evaluation:
        """Scores an (N, n) batch (or one (n,) row). The GIL is released while it runs;
        calls from several threads are served one at a time.

        Raises:
            ValueError: a wrong shape, a non-finite value or a gene outside its bounds
                (naming the row, the gene and the allowed range).
        """
        a, single = as_batch(x, self.n_genes)
        d = self._p.evaluate(a)
        if single:
            d = {k: v[0] for k, v in d.items()}
        return Evaluation(**{f.name: d[f.name] for f in fields(Evaluation)})

    def __call__(self, x) -> np.ndarray:
        """The scores alone: ``problem(x)`` is ``problem.evaluate(x).score``."""
        return self.evaluate(x).score

    def margins(
        self,
        x=None,
        *,
        gain_range=(0.1, 10.0),
        max_delay_ms: float = 1000.0,
        rounds: int = 3,
        candidates: int = 7,
        decay: float = 0.98,
        floor: float = 0.01,
        backend: str = "cpu",
    ) -> Margins:
        """The gain and delay margins by simulation of a gene vector (None: the config's
        gains), as ``quadtune-gpu check --margins``: every loop's output multiplied or
        delayed in turn on the config's step case (its ``sim.dt`` and ``sim.horizon``),
        bisected over ``rounds`` batches of ``candidates`` values per margin. ``backend`` is
        ``"cpu"`` (the f32 lanes), ``"reference"`` (f64) or ``"gpu"`` (the WGSL kernel on the
        config's ``[gpu] adapters``). A run settles when every loop's error spread over the
        last quarter of its second half is at most ``floor`` times the step size, or the four
        quarters' spreads fall by a fitted ratio of at most ``decay`` per quarter and the last
        is no larger than the two middle ones'.

        Raises:
            ValueError: a bad gene vector, a ``gain_range`` that does not bracket 1, a
                negative or too long ``max_delay_ms``, ``rounds``, ``candidates``,
                ``decay`` or ``floor`` out of range (naming it and its range).
        """
        a = self.x0 if x is None else np.asarray(x, dtype=np.float64)
        a = np.ascontiguousarray(a, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"x has shape {a.shape}: expected one gene vector ({self.n_genes},)")
        lo, hi = (float(v) for v in gain_range)
        d = self._p.margins(
            a,
            (lo, hi),
            float(max_delay_ms),
            int(rounds),
            int(candidates),
            float(decay),
            float(floor),
            str(backend),
        )
        return Margins(**{f.name: d[f.name] for f in fields(Margins)})

    def simulate(self, x=None, **kwargs):
        """One f64 reference run of a gene vector of this problem (None: the config's
        gains) on the config's case; keywords as :func:`quadtune.simulate`."""
        from .simulate import simulate

        return simulate(x, config=self.config_toml, **kwargs)

    def __repr__(self) -> str:
        return (
            f"Problem({self.n_genes} genes, {self.n_instances} instance(s), "
            f"backend {self.backend!r})"
        )


def _rebuild(config_toml: str, backend: Optional[str]) -> Problem:
    return Problem(config_toml, backend=backend)
