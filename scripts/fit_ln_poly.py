"""The three coefficients of src/num/special.rs' ln core, refitted (numpy only).

musl's logf writes ln(1 + f) = 2s + s R(s^2), s = f / (2 + f), |s| < (sqrt 2 - 1)/(sqrt 2 + 1),
with R_true(z) = 2 (atanh(s)/s - 1) and a four-term R. Three terms, c1 z + c2 z^2 + c3 z^3,
already leave max |s (R - R_true)| = 2.1e-10 (f32 coefficients), far below f32's 6e-8.
Lawson's iteration (reweighted least squares) converges to the minimax fit.

    python3 scripts/fit_ln_poly.py
"""
import numpy as np

s_max = (2**0.5 - 1) / (2**0.5 + 1)
s = np.linspace(1e-6, s_max * 1.0001, 20001)
z = s * s
target = 2 * (np.arctanh(s) / s - 1) * s
basis = np.stack([z**k * s for k in (1, 2, 3)], 1)
w = np.ones_like(s)
for _ in range(200):
    root = np.sqrt(w)
    c, *_ = np.linalg.lstsq(basis * root[:, None], target * root, rcond=None)
    w *= np.abs(basis @ c - target)
    w /= w.sum()
c32 = c.astype(np.float32)
err = np.abs(basis @ c32.astype(float) - target).max()
for k, v in enumerate(c32, 1):
    print(f"c{k} = {v!r} (bits {hex(v.view(np.uint32))})")
print(f"max |s (R - R_true)| = {err:.2e}")
