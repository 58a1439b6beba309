"""The degree-5 polynomial of src/num/special.rs' exp_nonneg, fitted (numpy only).

e^r = 1 + c1 r + ... + c5 r^5 on the Cody-Waite-reduced range |r| <= ln(2)/2, relative
minimax by Lawson's iteration (reweighted least squares); printed with the f32 bits and the
worst relative error of the f32 coefficients (Horner in f32 adds about one rounding).

    python3 scripts/fit_exp_poly.py
"""
import numpy as np

h = np.log(2) / 2 * 1.0005
r = np.linspace(-h, h, 20001)
e = np.exp(r)
basis = np.stack([r**k for k in range(1, 6)], 1) / e[:, None]
target = (e - 1) / e
w = np.ones_like(r)
for _ in range(300):
    root = np.sqrt(w)
    c, *_ = np.linalg.lstsq(basis * root[:, None], target * root, rcond=None)
    w *= np.abs(basis @ c - target)
    w /= w.sum()
c32 = c.astype(np.float32)
for k, v in enumerate(c32, 1):
    print(f"c{k} = {v!r} (bits {hex(v.view(np.uint32))})")
print(f"max relative error = {np.abs(basis @ c32.astype(float) - target).max():.2e}")
