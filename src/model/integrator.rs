//! Classic fixed-step fourth-order Runge-Kutta.

use crate::num::{set_where, Real};

/// The right-hand side f(t, x) of an ODE. A trait (with a blanket impl for closures) so that
/// the simulator's own right-hand sides are inlined methods: a closure is compiled apart from
/// the instruction-set copies that inline the integrator, and would not be vectorised.
pub trait Rhs<T, const N: usize> {
    /// How many leading states the slope reads. The others are quadratures (a cost integral:
    /// its slope does not depend on it), so no RK4 stage value of them is formed, and their
    /// entries of `x` are not read.
    const READS: usize = N;
    /// Writes f(t, x) into `out`: in place, since arrays of lane vectors are kilobytes and a
    /// returned array is one more copy. Only `x[..Self::READS]` may be read.
    fn slope(&mut self, t: T, x: &[T; N], out: &mut [T; N]);
}

impl<T, const N: usize, F: FnMut(T, &[T; N]) -> [T; N]> Rhs<T, N> for F {
    #[inline(always)]
    fn slope(&mut self, t: T, x: &[T; N], out: &mut [T; N]) {
        *out = self(t, x);
    }
}

/// One RK4 step of x' = f(t, x) from (t, x) over dt.
#[inline(always)]
pub fn rk4_step<T: Real, const N: usize>(
    f: &mut impl Rhs<T, N>,
    t: T,
    x: &[T; N],
    dt: T,
) -> [T; N] {
    let d = rk4_increment(f, t, x, dt);
    std::array::from_fn(|i| x[i] + d[i])
}

/// The increment x(t + dt) - x(t) of one RK4 step, so that callers can add it with
/// compensation ([`compensated_add`]): in f32 a settled state's tiny increments would
/// otherwise be rounded away against its size.
#[inline(always)]
pub fn rk4_increment<T: Real, const N: usize>(
    f: &mut impl Rhs<T, N>,
    t: T,
    x: &[T; N],
    dt: T,
) -> [T; N] {
    let mut k1 = [T::zero(); N];
    f.slope(t, x, &mut k1);
    rk4_increment_from(&k1, f, t, x, dt, &mut [[T::zero(); N]; 3])
}

/// [`rk4_increment`] with the first stage's slope `k1 = f(t, x)` already known (the
/// simulator computes it together with the controller's sample). `bufs` are its three stage
/// buffers (any contents: each is written before it is read), which a caller may keep from
/// step to step.
#[inline(always)]
pub fn rk4_increment_from<T: Real, const N: usize, F: Rhs<T, N>>(
    k1: &[T; N],
    f: &mut F,
    t: T,
    x: &[T; N],
    dt: T,
    bufs: &mut [[T; N]; 3],
) -> [T; N] {
    let half = T::c(0.5) * dt;
    // Stages 2-4 in a loop, not written out: the right-hand side (the whole closed loop, for
    // the controller at every stage) is then inlined once instead of three times.
    // Three buffers, written in place (arrays of lane vectors are kilobytes, and every copy is
    // a memmove): the stage state, k2 (then k2 + k3) and k3 (then k4). The sums are the same
    // operations in the same order as sixth * (k1 + 2 (k2 + k3) + k4).
    let [xs, k23, k] = bufs;
    let reads = F::READS.min(N);
    for s in 0..3 {
        let h = if s == 2 { dt } else { half };
        match s {
            0 => {
                for i in 0..reads {
                    xs[i] = x[i] + h * k1[i];
                }
            }
            1 => {
                for i in 0..reads {
                    xs[i] = x[i] + h * k23[i];
                }
            }
            _ => {
                for i in 0..reads {
                    xs[i] = x[i] + h * k[i];
                }
                for i in 0..N {
                    k23[i] += k[i];
                }
            }
        }
        let out = if s == 0 { &mut *k23 } else { &mut *k };
        f.slope(t + h, xs, out);
    }
    let sixth = dt / T::c(6.0);
    // Loops, not `array::from_fn`: its closure is compiled apart from the SIMD copies.
    let mut out = [T::zero(); N];
    for i in 0..N {
        out[i] = sixth * (k1[i] + T::c(2.0) * k23[i] + k[i]);
    }
    out
}

/// Kahan's compensated `sum += v`: `carry` keeps the low-order part that rounding dropped.
#[inline(always)]
pub fn compensated_add<T: Real>(sum: &mut T, carry: &mut T, v: T) {
    let y = v - *carry;
    let t = *sum + y;
    *carry = (t - *sum) - y;
    *sum = t;
}

/// Weight of sample k (at t_k = k dt, k = 0..=n) in the composite trapezoid rule over
/// [0, n dt]: dt/2 at both ends, dt inside. The simulator's cost integrals use it.
#[inline(always)]
pub fn trapezoid_weight<T: Real>(k: u32, n: u32, dt: T) -> T {
    if k == 0 || k == n {
        T::c(0.5) * dt
    } else {
        dt
    }
}

/// A running sum with Kahan compensation: in f32 it keeps a 50 000-term integral accurate
/// to a few ulps instead of drifting by sqrt(n) ulps per term.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct KahanSum<T> {
    pub sum: T,
    pub carry: T,
}

impl<T: Real> KahanSum<T> {
    pub fn zero() -> Self {
        KahanSum {
            sum: T::zero(),
            carry: T::zero(),
        }
    }
    /// The compensated total in f64: sum - carry (the carry holds the negated lost low part),
    /// read out the same way as the GPU's sums.
    pub fn value(&self) -> f64 {
        self.lane_value(0)
    }
    /// [`KahanSum::value`] of lane i.
    pub fn lane_value(&self, lane: usize) -> f64 {
        self.sum.lane(lane) - self.carry.lane(lane)
    }
    #[inline(always)]
    pub fn add(&mut self, v: T) {
        compensated_add(&mut self.sum, &mut self.carry, v);
    }
    /// Adds `v` in the lanes of `m` only (a frozen lane's sum stays as it is: adding 0 would
    /// still fold its carry in).
    #[inline(always)]
    pub fn add_where(&mut self, m: T::Mask, v: T) {
        let mut next = *self;
        next.add(v);
        set_where(m, &mut self.sum, next.sum);
        set_where(m, &mut self.carry, next.carry);
    }
}
