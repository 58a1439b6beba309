#!/usr/bin/env python3
"""Plots a `quadtune.simulate` trace with matplotlib (Agg backend): the tracked outputs
against their references, and the six controls. Writes a PNG.

    pip install ./python matplotlib
    python examples/python/plot_trace.py --out trace.png
    python examples/python/plot_trace.py --gains runs/tune-X/best-gains.toml --scenario circle
    QUADTUNE_EXAMPLE_HORIZON=5 python examples/python/plot_trace.py
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import quadtune as qt  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default=None, help="gains file (default: the paper's NLPID gains)")
    ap.add_argument("--config", default=None, help="config (default: configs/paper-nlpid.toml)")
    ap.add_argument("--scenario", default=None, help="step | circle | helix | square ...")
    env = os.environ.get("QUADTUNE_EXAMPLE_HORIZON")
    ap.add_argument("--horizon", type=float, default=float(env) if env else None,
                    help="simulated time, s (env QUADTUNE_EXAMPLE_HORIZON; default the paper's)")
    ap.add_argument("--out", default="trace.png")
    a = ap.parse_args()

    t = qt.simulate(a.gains, config=a.config, scenario=a.scenario, horizon=a.horizon)
    s = t.summary
    cols = t.columns()
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), sharex=True)
    tracked = [("x", "x_ref", "x, m"), ("y", "y_ref", "y, m"), ("z", "alt_ref", "z, m"),
               ("phi", "phi_ref", "phi, rad"), ("theta", "theta_ref", "theta, rad"),
               ("psi", "psi_ref", "psi, rad")]
    alt_sign = -1.0 if (cols["alt_ref"] * cols["z"]).mean() < 0 else 1.0
    for ax, (name, ref, label) in zip(axes.flat[:6], tracked):
        y = cols[name] * (alt_sign if name == "z" else 1.0)
        ax.plot(t.time, y, label=name)
        ax.plot(t.time, cols[ref], "--", label=ref)
        ax.set_ylabel(label)
        ax.legend(loc="best", fontsize=8)
    for ax, group in zip(axes.flat[6:], [("u_x", "u_y"), ("u_z",), ("u_phi", "u_theta", "u_psi")]):
        for u in group:
            ax.plot(t.time, cols[u], label=u)
        ax.set_xlabel("t, s")
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{s['controller'].upper()} on {s['scenario']} (dt {s['dt']} s, T {s['horizon']} s): "
                 f"OPI {s['opi']:.4f}{' DIVERGED' if s['diverged'] else ''}")
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)
    print(f"wrote {a.out} ({len(t.time)} samples, OPI {s['opi']:.6f})")


if __name__ == "__main__":
    main()
