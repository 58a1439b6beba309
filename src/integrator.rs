//! Classic fixed-step fourth-order Runge-Kutta.

use crate::real::Real;

/// One RK4 step of x' = f(t, x) from (t, x) over dt.
#[inline(always)]
pub fn rk4_step<T: Real, const N: usize>(
    f: &mut impl FnMut(T, &[T; N]) -> [T; N],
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
    f: &mut impl FnMut(T, &[T; N]) -> [T; N],
    t: T,
    x: &[T; N],
    dt: T,
) -> [T; N] {
    let half = T::c(0.5) * dt;
    let k1 = f(t, x);
    let x2: [T; N] = std::array::from_fn(|i| x[i] + half * k1[i]);
    let k2 = f(t + half, &x2);
    let x3: [T; N] = std::array::from_fn(|i| x[i] + half * k2[i]);
    let k3 = f(t + half, &x3);
    let x4: [T; N] = std::array::from_fn(|i| x[i] + dt * k3[i]);
    let k4 = f(t + dt, &x4);
    let sixth = dt / T::c(6.0);
    std::array::from_fn(|i| sixth * (k1[i] + T::c(2.0) * (k2[i] + k3[i]) + k4[i]))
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
        self.sum.f64() - self.carry.f64()
    }
    #[inline(always)]
    pub fn add(&mut self, v: T) {
        compensated_add(&mut self.sum, &mut self.carry, v);
    }
}
