"""The refitted polynomials of src/num/special.rs (numpy only), by Lawson's iteration
(reweighted least squares, which converges to the minimax fit); each is printed with its f32
bits and the worst error of the f32 coefficients.

- The ln core: musl's logf writes ln(1 + f) = 2s + s R(s^2), s = f / (2 + f),
  |s| < (sqrt 2 - 1)/(sqrt 2 + 1), R_true(z) = 2 (atanh(s)/s - 1), with a four-term R.
  Three terms, c1 z + c2 z^2 + c3 z^3 (LG1-LG3), leave max |s (R - R_true)| = 2.1e-10.
- LOG2P: log2(1 + f) = s P(s^2) with P = c0 + c1 z + c2 z^2 + c3 z^3 (the power's base-2
  logarithm), max |s P - log2(1 + f)| = 5.3e-9.
- EXP2_6: 2^r = 1 + c1 r + ... + c6 r^6 on |r| <= 1/2 (r = y - round(y)), relative error
  1.6e-8 (evaluated in f32 by Estrin's scheme: within 1.2 ulp; degree 5 reaches 2.4 ulp).

    python3 scripts/fit_special_poly.py
"""
import numpy as np


def lawson(basis, target, rounds=300):
    w = np.ones(len(target))
    for _ in range(rounds):
        root = np.sqrt(w)
        c, *_ = np.linalg.lstsq(basis * root[:, None], target * root, rcond=None)
        w *= np.abs(basis @ c - target)
        w /= w.sum()
    c32 = c.astype(np.float32)
    return c32, np.abs(basis @ c32.astype(float) - target).max()


def show(name, c32, err, what):
    print(name)
    for k, v in enumerate(c32, 1):
        print(f"  c{k} = {v!r} (bits {hex(v.view(np.uint32))})")
    print(f"  {what} = {err:.2e}")


s_max = (2**0.5 - 1) / (2**0.5 + 1)
s = np.linspace(1e-6, s_max * 1.0001, 20001)
z = s * s
# 200 and 300 rounds: the fixed stops that gave the source's constants (more rounds move the
# last bit of a coefficient, not the error).
c, err = lawson(np.stack([z**k * s for k in (1, 2, 3)], 1), 2 * (np.arctanh(s) / s - 1) * s, 200)
show("ln core R (LG1-LG3)", c, err, "max |s (R - R_true)|")

c, err = lawson(np.stack([z**k * s for k in (0, 1, 2, 3)], 1), 2 * np.arctanh(s) / np.log(2), 200)
show("LOG2P", c, err, "max |s P - log2(1 + f)|")

h = 0.5 * 1.0005
r = np.linspace(-h, h, 20001)
e = np.exp2(r)
c, err = lawson(np.stack([r**k for k in range(1, 7)], 1) / e[:, None], (e - 1) / e)
show("EXP2_6 (lowest power first)", c, err, "max relative error")
