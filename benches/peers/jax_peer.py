#!/usr/bin/env python3
"""JAX peer of quadtune-gpu's closed loop: a yardstick for the Rust evaluators' throughput.

It computes what src/sim/ computes under the default reading (src/sim/physics.rs
`Reading::default()`) on the step scenario: the 12-state quadrotor of eq. 3, the NLPID
cascade (x, y, altitude outside; phi, theta, psi inside; eq. 15 as printed), RK4 with Kahan-
compensated state updates, the controller held over the step ("zoh") or evaluated at every
RK4 stage ("every-stage", the error integrals and the cost integrals as ODE states), and
ITAE / USQR as Kahan-compensated sums (zoh: trapezoid over the step samples; every-stage: the
RK4 increments, two triangles where e changes sign within a step). f32 throughout, jit + vmap over the
population, lax.scan over the RK4 steps, the population sharded over the host devices,
|b|^a written as exp(a ln|b|).

    python3 benches/peers/jax_peer.py --population 4096 --horizon 10 --dt 1e-3 --mode both
    python3 benches/peers/jax_peer.py --population 8 --horizon 10 --mode both --check

Throughput is evaluations/s (one individual over one scenario), timed after an untimed
ahead-of-time compile. `--check` compares per-genome OPI and per-axis ITAE / USQR with the
Rust f64 reference (`quadtune-gpu simulate --gains FILE --json --backend reference`).

The closed loop lives in `closed_loop` (and the helpers right above it): when the Rust
side changes, change it there.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

# XLA reads its flags once, at import: the host devices must be set up before jax loads.
DEVICES_FLAG = "--xla_force_host_platform_device_count"
# XLA:CPU expands `optimization_barrier` away (pass "cse_barrier_expander") before it fuses;
# its fusion then duplicates cheap unary producers (sin, cos, floor, ...) into every consumer,
# so the whole RK4 chain was recomputed for each of the ~100 outputs of a step (336 sines
# where 15 are needed). Keeping the pass off keeps the barriers below, which materialise the
# trigonometry and each RK4 stage once.
BARRIER_FLAG = "--xla_disable_hlo_passes=cse_barrier_expander"


def _set_xla_flags(n, barriers):
    flags = os.environ.get("XLA_FLAGS", "")
    if DEVICES_FLAG not in flags:
        flags = f"{flags} {DEVICES_FLAG}={n}"
    if barriers and "--xla_disable_hlo_passes" not in flags:
        flags = f"{flags} {BARRIER_FLAG}"
    os.environ["XLA_FLAGS"] = flags.strip()


def _early_devices(argv):
    # --devices must act before `import jax`, so it is read ahead of argparse.
    for i, a in enumerate(argv):
        if a == "--devices" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--devices="):
            return a.split("=", 1)[1]
    return "2"


USE_BARRIERS = "--no-barriers" not in sys.argv[1:]
if __name__ == "__main__":
    _set_xla_flags(_early_devices(sys.argv[1:]), USE_BARRIERS)

from importlib.metadata import version as _version  # noqa: E402
import numpy as np  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from jax.sharding import Mesh, NamedSharding, PartitionSpec  # noqa: E402

F32 = np.float32

# ---------------------------------------------------------------- constants (src/model/mod.rs, src/model/paper.rs)

# Table 2 (src/model/mod.rs `Vehicle::default`).
MASS, GRAVITY = 0.964, 9.81
IX, IY, IZ = 8.5532e-3, 8.5532e-3, 1.476e-2

# Table 5 (src/model/paper.rs `nlpid_gains`), loops x, y, z, phi, theta, psi; per loop eq. 19's order
# k11, k12, k21, k22, k31, k32, mu1, mu2, mu3, alpha1, alpha2, alpha3.
LOOPS = ["x", "y", "z", "phi", "theta", "psi"]
PARAMS = ["k11", "k12", "k21", "k22", "k31", "k32",
          "mu1", "mu2", "mu3", "alpha1", "alpha2", "alpha3"]
PAPER_NLPID = np.array([
    [1.51, 0.04, 1.13, 0.18, 1.81e-6, 1e-6, 0.11, 0.08, 0.18, 0.93, 0.93, 0.95],
    [1.38, 0.03, 2.51, 0.04, 5.72e-5, 8.69e-6, 0.08, 0.36, 0.6, 0.93, 0.92, 0.93],
    [27.5, 8.76, 8.8, 4.71, 18.49, 10.02, 0.31, 0.36, 0.98, 0.96, 0.97, 0.97],
    [0.77, 0.06, 0.2, 0.04, 1.08, 0.08, 0.07, 0.56, 0.58, 0.96, 0.96, 0.97],
    [0.48, 0.03, 0.08, 0.12, 0.88, 0.11, 0.84, 1.43, 0.28, 0.96, 1.0, 0.97],
    [0.76, 0.16, 0.17, 0.11, 0.27, 0.08, 0.25, 0.46, 0.81, 0.98, 0.95, 0.92],
]).reshape(72)

# src/sim/cost.rs `CostWeights::default` (eq. 19): w1 = 0.6, w2 = 0.4, N1 = 1; per axis w_hat, N2.
ITAE_W, USQR_W = 0.6, 0.4
AXIS_W = np.array([0.25, 0.25, 0.25, 0.0, 0.0, 0.25])
USQR_NORM = np.array([1.0, 1.0, 4500.0, 1.0, 1.0, 1.0])
# src/sim/physics.rs `Divergence::default`.
MAX_POSITION, MAX_VELOCITY, MAX_TILT, MAX_RATE, PENALTY = 1e3, 1e3, 1.5, 1e3, 1e6
MIN_THRUST_FRACTION = 0.1  # Reading::default().min_thrust_fraction
EXP_ARG_MAX = 80.0  # src/model/controller.rs

# Constants in f32 as the Rust `T::c(f64 expression)` makes them: computed in f64, then rounded.
INV_MASS = F32(1.0 / MASS)
G = F32(GRAVITY)
INV_I = [F32(1.0 / IX), F32(1.0 / IY), F32(1.0 / IZ)]
GYRO = [F32((IY - IZ) / IX), F32((IZ - IX) / IY), F32((IX - IY) / IZ)]
M32 = F32(MASS)
MIN_THRUST = F32(MIN_THRUST_FRACTION * MASS * GRAVITY)
ALT_SIGN = F32(-1.0)  # AltitudeSign::Up: the altitude loop tracks -z
PI32, TAU32 = F32(np.pi), F32(2 * np.pi)
HALF, SIXTH, THIRD = F32(0.5), F32(1.0 / 6.0), F32(1.0 / 3.0)  # itae_across_a_crossing

# ---------------------------------------------------------------- the closed loop


# Materialisation points (see BARRIER_FLAG); `--no-barriers` for the A/B.
BARRIER = jax.lax.optimization_barrier if USE_BARRIERS else (lambda v: v)


def wrap_angle(a):
    # src/num/mod.rs `wrap_angle`: into [-pi, pi) before sin/cos.
    inside = (a >= -PI32) & (a < PI32)
    return jnp.where(inside, a, a - TAU32 * jnp.floor((a + PI32) / TAU32))


def trig_of(phi, th, psi):
    w = [wrap_angle(a) for a in (phi, th, psi)]
    # sphi, cphi, sth, cth, spsi, cpsi, computed once per state (see BARRIER_FLAG).
    return BARRIER([f(a) for a in w for f in (jnp.sin, jnp.cos)])


def output_rates(s, tr):
    """Inertial velocity and Euler-angle rates (eq. 3, first and third blocks)."""
    sphi, cphi, sth, cth, spsi, cpsi = tr
    u, v, w, p, q, r = s[6:12]
    r00, r01, r02 = cpsi * cth, cpsi * sphi * sth - cphi * spsi, sphi * spsi + cphi * cpsi * sth
    r10, r11, r12 = cth * spsi, cphi * cpsi + sphi * spsi * sth, cphi * spsi * sth - cpsi * sphi
    r20, r21, r22 = -sth, cth * sphi, cphi * cth
    vel = [r00 * u + r01 * v + r02 * w, r10 * u + r11 * v + r12 * w, r20 * u + r21 * v + r22 * w]
    tth = sth / cth
    eul = [p + sphi * tth * q + cphi * tth * r, cphi * q - sphi * r, (sphi * q + cphi * r) / cth]
    return vel, eul


def derivative(s, tr, rates, thrust, torque):
    """Eq. 3 without wind (src/model/mod.rs `derivative`); `rates` from `output_rates`."""
    sphi, cphi, sth, cth, _, _ = tr
    vel, eul = rates
    u, v, w, p, q, r = s[6:12]
    return vel + eul + [
        r * v - q * w - G * sth,
        -r * u + p * w + G * sphi * cth,
        q * u - p * v + G * cphi * cth - thrust * INV_MASS,
        GYRO[0] * r * q + torque[0] * INV_I[0],
        GYRO[1] * p * r + torque[1] * INV_I[1],
        GYRO[2] * p * q + torque[2] * INV_I[2],
    ]


def nlpid_term(k1, k2, mu, alpha, b):
    """f(b) of eq. 6: (k1 + k2 / (1 + exp(min(mu b^2, 80)))) sign(b) |b|^alpha, the power as
    exp(alpha ln|b|); k2 = 0 and alpha = 1 give the exact values, as in src/model/controller.rs."""
    gain = jnp.where(k2 == 0, k1, k1 + k2 / (1 + jnp.exp(jnp.minimum(mu * b * b, EXP_ARG_MAX))))
    a = jnp.abs(b)
    safe = jnp.where(a == 0, F32(1), a)
    mag = jnp.where(a == 0, F32(0), jnp.where(alpha == 1, a, jnp.exp(alpha * jnp.log(safe))))
    return gain * jnp.where(b < 0, -mag, mag)


def nlpid(p, e, ed, ei):
    return (nlpid_term(p[0], p[1], p[6], p[9], e) + nlpid_term(p[2], p[3], p[7], p[10], ed)
            + nlpid_term(p[4], p[5], p[8], p[11], ei))


def control(gains, x, carry, tr, rates, integral):
    """The cascade at one sample (src/sim/cascade.rs `control`), step reference r = 1 on x, y,
    altitude and psi with zero rates. `integral(l, e)` gives loop l's error integral.
    Returns the six errors and the six controls (U_x, U_y, f_t, tau_x, tau_y, tau_z)."""
    vel, eul = rates
    spsi, cpsi = tr[4], tr[5]
    errors, controls = [], []

    def law(l, e, ed):
        errors.append(e)
        controls.append(nlpid(gains[l], e, ed, integral(l, e)))

    law(0, (1 - x[0]) + carry[0], -vel[0])
    law(1, (1 - x[1]) + carry[1], -vel[1])
    law(2, (1 - ALT_SIGN * x[2]) + ALT_SIGN * carry[2], -(ALT_SIGN * vel[2]))
    # Eq. 15 as printed (OuterMixing::PaperEq15), m / f_t with the live thrust floored.
    g = M32 / jnp.maximum(controls[2], MIN_THRUST)
    ux, uy = controls[0], controls[1]
    phi_de = g * (-spsi * ux + cpsi * uy)
    theta_de = g * (-spsi * ux - cpsi * uy)
    law(3, (phi_de - x[3]) + carry[3], -eul[0])
    law(4, (theta_de - x[4]) + carry[4], -eul[1])
    law(5, (1 - x[5]) + carry[5], -eul[2])
    return errors, controls


def kahan(s, c, v):
    """src/model/integrator.rs `compensated_add`: returns the new (sum, carry)."""
    y = v - c
    t = s + y
    return t, (t - s) - y


def kahan_all(s, c, v):
    out = [kahan(a, b, d) for a, b, d in zip(s, c, v)]
    return [o[0] for o in out], [o[1] for o in out]


def within_bounds(x):
    ok = jnp.all(jnp.isfinite(jnp.stack(x)))
    for i in range(12):
        bound = [MAX_POSITION] * 3 + [MAX_TILT, MAX_TILT, np.inf] + [MAX_VELOCITY] * 3 + [MAX_RATE] * 3
        if np.isfinite(bound[i]):
            ok = ok & (jnp.abs(x[i]) <= F32(bound[i]))
    return ok


def itae_across_a_crossing(t, dt, a, b, rk4):
    """src/sim/cost.rs `itae_across_a_crossing`: the ITAE increment over [t, t + dt] with the error
    going from `a` (stage 1) to `b` (stage 4): `rk4`, unless e changes sign, where t |e| is
    integrated exactly for e linear between the ends (two triangles)."""
    crossing = (a < 0) ^ (b < 0)
    aa, ab = jnp.abs(a), jnp.abs(b)
    s0 = dt * aa / (aa + ab)  # NaN where 0 / 0, in lanes that are not selected
    rest = dt - s0
    before = aa * (t * s0 * HALF + s0 * s0 * SIXTH)
    after = ab * ((t + s0) * rest * HALF + rest * rest * THIRD)
    return jnp.where(crossing, before + after, rk4)


def closed_loop(genome, steps, dt, mode, unroll=1):
    """One individual on the step scenario for `steps` RK4 steps of `dt` (f32), controller
    "zoh" or "every-stage". Returns ITAE and USQR of the six loops as Kahan (sum, carry)
    pairs, the alive flag and the plant steps taken (src/sim/step.rs `RunState::advance`)."""
    dt = F32(dt)
    half_dt = F32(0.5) * dt
    sixth_dt = dt / F32(6)
    gains = [[genome[l * 12 + i] for i in range(12)] for l in range(6)]
    zero = jnp.zeros((), jnp.float32)
    z6, z12 = [zero] * 6, [zero] * 12

    def sample_at(st, first):
        """The sample at the start of a step: (errors, controls, new integral state, trig,
        rates); the trig and rates are shared with the first RK4 stage."""
        x, xc = st["x"], st["xc"]
        tr = trig_of(x[3], x[4], x[5])
        rates = output_rates(x, tr)
        if mode == "every-stage":
            err, u = control(gains, x, xc, tr, rates, lambda l, e: st["ei"][l])
            return err, u, (st["ei"], st["eic"], st["ep"]), tr, rates
        # ZOH: each loop's integral trapezoid-updated with its new error before the law.
        ei, eic, ep = list(st["ei"]), list(st["eic"]), list(st["ep"])

        def integral(l, e):
            inc = jnp.where(first, zero, half_dt * (ep[l] + e))
            ei[l], eic[l] = kahan(ei[l], eic[l], inc)
            ep[l] = e
            return ei[l]

        err, u = control(gains, x, xc, tr, rates, integral)
        return err, u, (ei, eic, ep), tr, rates

    def zoh_increment(x, tr, rates, u):
        """RK4 increment of the plant under the held actuation (stage 1 from the sample)."""
        k1 = BARRIER(derivative(x, tr, rates, u[2], u[3:6]))

        def f(s):
            trs = trig_of(s[3], s[4], s[5])
            return BARRIER(derivative(s, trs, output_rates(s, trs), u[2], u[3:6]))
        k2 = f([a + half_dt * b for a, b in zip(x, k1)])
        k3 = f([a + half_dt * b for a, b in zip(x, k2)])
        k4 = f([a + dt * b for a, b in zip(x, k3)])
        return [sixth_dt * (a + F32(2) * (b + c) + d) for a, b, c, d in zip(k1, k2, k3, k4)]

    def stage_slope(ts, xs, tr, rates, err, u):
        """src/sim/stage.rs `stage_slope`: plant, error integrals, then t |e| and U^2 per loop."""
        return (derivative(xs, tr, rates, u[2], u[3:6]) + list(err)
                + [ts * jnp.abs(e) for e in err] + [c * c for c in u])

    def every_stage_increment(t, x, xc, ei, tr, rates, err1, u1):
        """src/sim/stage.rs `every_stage_step`: one RK4 step of the plant augmented with the error
        integrals and the cost integrals (these start at 0 each step, so they do not feed
        back), the sample reused as stage 1, the controller at stages 2-4 against the
        step-start carry. Returns the increments of the 30 states and stage 4's errors."""
        k1 = BARRIER(stage_slope(t, x, tr, rates, err1, u1))
        aug = list(x) + list(ei)
        ks, err = [k1], err1
        for ts, h in ((t + half_dt, half_dt), (t + half_dt, half_dt), (t + dt, dt)):
            s = [a + h * b for a, b in zip(aug, ks[-1])]
            xs, ints = s[:12], s[12:18]
            trs = trig_of(xs[3], xs[4], xs[5])
            rs = output_rates(xs, trs)
            err, us = control(gains, xs, xc, trs, rs, lambda l, e: ints[l])
            k, err = BARRIER((stage_slope(ts, xs, trs, rs, err, us), err))
            ks.append(k)
        k1, k2, k3, k4 = ks
        d = [sixth_dt * (a + F32(2) * (b + c) + e) for a, b, c, e in zip(k1, k2, k3, k4)]
        return d, err

    def add_costs(st, itae, usqr, alive):
        """Kahan-adds the cost increments where the run is alive (src/model/integrator.rs
        `KahanSum::add_where`: a frozen run keeps its sum and carry)."""
        cost = {}
        for name, terms in (("itae", itae), ("usqr", usqr)):
            s, c = kahan_all(st[name], st[name + "c"], terms)
            cost[name] = [jnp.where(alive, a, b) for a, b in zip(s, st[name])]
            cost[name + "c"] = [jnp.where(alive, a, b) for a, b in zip(c, st[name + "c"])]
        return cost

    def body(st, k):
        alive = st["alive"]
        t = k.astype(jnp.float32) * dt
        first = k == 0
        err, u, (ei, eic, ep), tr, rates = sample_at(st, first)
        if mode == "zoh":
            # Trapezoid over the step samples: the end samples weigh one half.
            w = jnp.where(first, half_dt, dt)
            new = dict(st, **add_costs(st, [w * t * jnp.abs(e) for e in err],
                                       [w * c * c for c in u], alive))
            dx = zoh_increment(st["x"], tr, rates, u)
        else:
            d, err4 = every_stage_increment(t, st["x"], st["xc"], ei, tr, rates, err, u)
            dx = d[:12]
            ei, eic = kahan_all(ei, eic, d[12:18])
            itae = [itae_across_a_crossing(t, dt, a, b, r) for a, b, r in zip(err, err4, d[18:24])]
            new = dict(st, **add_costs(st, itae, d[24:30], alive))
        x, xc = kahan_all(st["x"], st["xc"], dx)
        ok = within_bounds(x)
        keep = lambda a, b: [jnp.where(alive, p, q) for p, q in zip(a, b)]  # noqa: E731
        new.update(x=keep(x, st["x"]), xc=keep(xc, st["xc"]), ei=keep(ei, st["ei"]),
                   eic=keep(eic, st["eic"]), ep=keep(ep, st["ep"]),
                   alive=alive & ok, steps=jnp.where(alive & ~ok, k + 1, st["steps"]))
        return new, None

    st0 = dict(x=z12, xc=z12, ei=z6, eic=z6, ep=z6, itae=z6, itaec=z6, usqr=z6, usqrc=z6,
               alive=jnp.array(True), steps=jnp.array(steps, jnp.int32))
    st, _ = jax.lax.scan(body, st0, jnp.arange(steps, dtype=jnp.int32), unroll=unroll)
    if mode == "zoh":
        # The last sample (t = N dt) only adds to the costs (its trapezoid weight dt / 2);
        # every-stage adds nothing there, its costs are the RK4 increments of the steps.
        err, u, _, _, _ = sample_at(st, jnp.array(steps == 0))
        t_end = jnp.array(steps, jnp.int32).astype(jnp.float32) * dt
        st.update(add_costs(st, [half_dt * t_end * jnp.abs(e) for e in err],
                            [half_dt * c * c for c in u], st["alive"]))
    return {k: jnp.stack(st[k]) for k in ("itae", "itaec", "usqr", "usqrc")} | {
        "alive": st["alive"], "steps": st["steps"]}


# ---------------------------------------------------------------- population, scoring, timing


def population(n, seed, sigma):
    """The paper's NLPID gains, each gene times exp(N(0, sigma)), fixed seed."""
    rng = np.random.default_rng(seed)
    return PAPER_NLPID[None, :] * np.exp(rng.normal(0.0, sigma, size=(n, 72)))


def build(n, steps, dt, mode, unroll=1):
    """The compiled, sharded evaluator for n genomes (n a multiple of the device count)."""
    mesh = Mesh(np.array(jax.devices()), ("pop",))
    # Gene-major (72, n): each gene's column is contiguous, which XLA reads 1.8x faster than
    # the (n, 72) layout (measured at n = 4096, zoh, shared 2-core machine).
    rows = NamedSharding(mesh, PartitionSpec(None, "pop"))
    fn = jax.jit(jax.vmap(lambda g: closed_loop(g, steps, dt, mode, unroll), in_axes=1),
                 in_shardings=rows, out_shardings=NamedSharding(mesh, PartitionSpec("pop")))
    spec = jax.ShapeDtypeStruct((72, n), jnp.float32, sharding=rows)
    return fn.lower(spec).compile(), rows


def evaluate(genomes, steps, dt, mode, unroll=1):
    """Costs of each genome in f64: dict of itae, usqr (n, 6), opi, diverged, steps, and the
    timings. Pads the population to a multiple of the device count."""
    n = len(genomes)
    nd = jax.device_count()
    padded = -(-n // nd) * nd
    g = np.concatenate([genomes, np.repeat(genomes[:1], padded - n, axis=0)]).astype(F32)
    t0 = time.perf_counter()
    exe, rows = build(padded, steps, dt, mode, unroll)
    compile_s = time.perf_counter() - t0
    g = jax.device_put(np.ascontiguousarray(g.T), rows)
    t0 = time.perf_counter()
    out = jax.block_until_ready(exe(g))
    run_s = time.perf_counter() - t0
    out = {k: np.asarray(v)[:n] for k, v in out.items()}
    return score(out, steps) | {"compile_s": compile_s, "run_s": run_s}


def score(out, steps):
    """Eq. 19's OPI, or the divergence penalty (src/sim/cost.rs `RunCosts::score`)."""
    itae = out["itae"].astype(np.float64) - out["itaec"].astype(np.float64)
    usqr = out["usqr"].astype(np.float64) - out["usqrc"].astype(np.float64)
    axis = ITAE_W * itae + USQR_W * usqr / USQR_NORM
    diverged = ~out["alive"] | ~np.all(np.isfinite(itae) & np.isfinite(usqr), axis=1)
    frac = np.clip(out["steps"] / max(steps, 1), 0.0, 1.0)
    opi = np.where(diverged, PENALTY * (2.0 - frac), axis @ AXIS_W)
    return {"itae": itae, "usqr": usqr, "opi": opi, "diverged": diverged,
            "steps": out["steps"]}


# ---------------------------------------------------------------- --check against the Rust f64 reference


def gains_toml(genome):
    lines = ['controller = "nlpid"']
    for l, name in enumerate(LOOPS):
        kv = ", ".join(f"{p} = {float(genome[l * 12 + i])!r}" for i, p in enumerate(PARAMS))
        lines.append(f"{name} = {{ {kv} }}")
    return "\n".join(lines) + "\n"


def rust_reference(binary, genome, horizon, dt, mode):
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(gains_toml(genome))
        path = f.name
    try:
        cmd = [binary, "simulate", "--gains", path, "--json", "--backend", "reference",
               "--horizon", repr(horizon), "--dt", repr(dt),
               "--set", f"reading.control_update={mode}"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"error: {' '.join(cmd)} failed ({res.returncode}): {res.stderr.strip()}")
        return json.loads(res.stdout)
    finally:
        os.unlink(path)


def check(jx, genomes, horizon, dt, mode, binary, opi_tol, axis_tol, weighted_tol):
    """Relative differences of the JAX f32 costs `jx` (from `evaluate`) against the Rust f64
    reference for each of `genomes` (the first rows of the evaluated population), and the
    tolerances they break: OPI `opi_tol`; per-axis ITAE / USQR `weighted_tol` on the weighted
    axes (x, y, z, psi), `axis_tol` on the weight-0 phi / theta axes (small attitude errors,
    the most f32-sensitive). A diverged run must diverge after the same number of steps."""
    rows, failures = [], []
    rel = lambda a, b: abs(a - b) / max(abs(b), 1e-30)  # noqa: E731
    for i, g in enumerate(genomes):
        r = rust_reference(binary, g, horizon, dt, mode)
        row = {"genome": i, "opi_jax": float(jx["opi"][i]), "opi_rust": r["opi"],
               "opi_rel": rel(jx["opi"][i], r["opi"]),
               "diverged_jax": bool(jx["diverged"][i]), "diverged_rust": r["diverged"],
               "steps_jax": int(jx["steps"][i]), "steps_rust": r["steps"]}
        for kind in ("itae", "usqr"):
            for a, ax in enumerate(LOOPS):
                row[f"{kind}_{ax}_rel"] = rel(jx[kind][i, a], r["axes"][ax][kind])
        row["weighted_axes_max_rel"] = max(
            row[f"{k}_{ax}_rel"] for k in ("itae", "usqr") for ax in ("x", "y", "z", "psi"))
        row["phi_theta_max_rel"] = max(
            row[f"{k}_{ax}_rel"] for k in ("itae", "usqr") for ax in ("phi", "theta"))
        rows.append(row)
        if row["diverged_jax"] != row["diverged_rust"]:
            failures.append(f"genome {i}: diverged {row['diverged_jax']} (JAX) vs "
                            f"{row['diverged_rust']} (Rust)")
        elif row["diverged_rust"]:
            if row["steps_jax"] != row["steps_rust"]:
                failures.append(f"genome {i}: diverged after {row['steps_jax']} (JAX) vs "
                                f"{row['steps_rust']} (Rust) steps")
        else:
            for what, v, tol in (("OPI", row["opi_rel"], opi_tol),
                                 ("x/y/z/psi ITAE, USQR", row["weighted_axes_max_rel"], weighted_tol),
                                 ("phi/theta ITAE, USQR", row["phi_theta_max_rel"], axis_tol)):
                if not v <= tol:
                    failures.append(f"genome {i}: {what} relative difference {v:.3g} > {tol:g}")
    return rows, failures


# ---------------------------------------------------------------- command line


def positive(kind, name, lo=None):
    def parse(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {s!r} is not a number")
        if not (np.isfinite(v) and v > 0 and (lo is None or v >= lo)):
            raise argparse.ArgumentTypeError(f"{name} = {s} is outside the allowed range (0, inf)")
        return v
    return parse


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=positive(int, "--population"), default=4096)
    ap.add_argument("--horizon", type=positive(float, "--horizon"), default=10.0, help="T, s")
    ap.add_argument("--dt", type=positive(float, "--dt"), default=1e-3, help="RK4 step, s")
    ap.add_argument("--mode", choices=["zoh", "every-stage", "both"], default="both",
                    help="reading.control_update (both: one after the other)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sigma", type=float, default=0.1, help="gene perturbation: exp(N(0, sigma))")
    ap.add_argument("--devices", type=positive(int, "--devices"), default=2,
                    help="host devices the population is sharded over (sets XLA_FLAGS "
                         f"{DEVICES_FLAG} unless XLA_FLAGS already has it)")
    ap.add_argument("--repeats", type=positive(int, "--repeats"), default=1,
                    help="timed runs per mode (the best is reported)")
    ap.add_argument("--check", action="store_true",
                    help="compare the first --check-genomes genomes of the timed run with the Rust "
                         "f64 reference (exit 1 on disagreement)")
    ap.add_argument("--check-genomes", type=positive(int, "--check-genomes"), default=4)
    ap.add_argument("--binary", default=os.path.join(os.path.dirname(__file__), "..", "..",
                                                     "target", "release", "quadtune-gpu"))
    ap.add_argument("--opi-tol", type=float, default=1e-4)
    ap.add_argument("--weighted-tol", type=float, default=1e-3)
    ap.add_argument("--axis-tol", type=float, default=2e-2)
    ap.add_argument("--no-timing", action="store_true", help="with --check: skip the timed runs")
    ap.add_argument("--unroll", type=positive(int, "--unroll"), default=1,
                    help="RK4 steps per lax.scan iteration")
    ap.add_argument("--no-barriers", action="store_true",
                    help="no optimization_barrier at the trigonometry and the RK4 stages, and "
                         f"XLA_FLAGS without {BARRIER_FLAG} (the slow layout, for the A/B)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if not (np.isfinite(a.sigma) and a.sigma >= 0):
        ap.error(f"--sigma = {a.sigma} is outside the allowed range [0, inf)")
    steps = int(round(a.horizon / a.dt))
    if steps < 1 or steps > 10**8:
        ap.error(f"--horizon / --dt = {steps} steps is outside the allowed range [1, 1e8]")
    if jax.device_count() != a.devices:
        ap.error(f"--devices = {a.devices} but jax sees {jax.device_count()} devices "
                 f"(XLA_FLAGS = {os.environ.get('XLA_FLAGS', '')!r})")
    modes = ["zoh", "every-stage"] if a.mode == "both" else [a.mode]
    if a.check and not os.path.isfile(a.binary):
        ap.error(f"--binary = {a.binary} does not exist (run `cargo build --release` first)")
    genomes = population(a.population, a.seed, a.sigma)
    report = {
        "peer": "jax", "jax": jax.__version__, "jaxlib": _version("jaxlib"),
        "numpy": np.__version__, "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} logical CPUs",
        "devices": [str(d) for d in jax.devices()], "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "population": a.population, "horizon": a.horizon, "dt": a.dt, "steps": steps,
        "seed": a.seed, "sigma": a.sigma, "scenario": "step", "results": {}}
    ok = True
    for mode in modes:
        res = {}
        # One compile and one run per mode: the check reads the first rows of the timed run.
        n_eval = a.check_genomes if a.no_timing else a.population
        runs = [evaluate(genomes[:n_eval], steps, a.dt, mode, a.unroll)
                for _ in range(1 if a.no_timing else a.repeats)]
        if not a.no_timing:
            best = min(r["run_s"] for r in runs)
            conv = ~runs[0]["diverged"]
            res.update(compile_s=runs[0]["compile_s"], run_s=[r["run_s"] for r in runs],
                       evaluations_per_s=a.population / best,
                       instance_steps_per_s=a.population * steps / best,
                       diverged=int((~conv).sum()),
                       mean_opi_converged=float(np.mean(runs[0]["opi"][conv])) if conv.any() else None)
            if not a.json:
                print(f"{mode}: population {a.population}, T = {a.horizon} s, dt = {a.dt} s: "
                      f"{res['evaluations_per_s']:.1f} evaluations/s, "
                      f"{res['instance_steps_per_s']:.3g} instance-steps/s "
                      f"(best of {a.repeats}: {best:.2f} s; compile {res['compile_s']:.1f} s; "
                      f"{res['diverged']} diverged)", flush=True)
        if a.check:
            k = min(a.check_genomes, a.population)
            rows, failures = check(runs[0], genomes[:k], a.horizon, a.dt, mode, a.binary,
                                   a.opi_tol, a.axis_tol, a.weighted_tol)
            res["check"] = {"rows": rows, "failures": failures, "passed": not failures,
                            "tolerances": {"opi": a.opi_tol, "weighted_axes": a.weighted_tol,
                                           "phi_theta": a.axis_tol}}
            ok &= not failures
            if not a.json:
                print(f"check {mode}: {len(rows)} genomes vs Rust f64 "
                      f"({'passed' if not failures else 'FAILED'})")
                for r in rows:
                    state = (f"diverged after {r['steps_jax']} / {r['steps_rust']} steps"
                             if r["diverged_rust"] or r["diverged_jax"] else "converged")
                    print(f"  genome {r['genome']}: OPI {r['opi_jax']:.7g} vs {r['opi_rust']:.7g} "
                          f"(rel {r['opi_rel']:.2e}); x/y/z/psi max rel "
                          f"{r['weighted_axes_max_rel']:.2e}; phi/theta max rel "
                          f"{r['phi_theta_max_rel']:.2e}; {state}")
                for f in failures:
                    print(f"  {f}")
        report["results"][mode] = res
    if a.json:
        print(json.dumps(report, indent=2, default=float))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
