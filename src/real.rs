//! The scalar type the simulation is generic over: `f64` is the reference, `f32` mirrors the GPU.

use num_traits::Float;

/// A floating-point scalar usable by the model, controllers and integrator.
pub trait Real: Float + Send + Sync + std::fmt::Debug + std::ops::AddAssign + 'static {
    /// Converts an `f64` constant into this type.
    fn c(v: f64) -> Self;
    /// Widens to `f64` (for reporting).
    fn f64(self) -> f64;
}

impl Real for f64 {
    #[inline(always)]
    fn c(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline(always)]
    fn c(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}

/// Wraps an angle into [-pi, pi) before it reaches sin/cos, so f32 trigonometry keeps its precision.
/// (The state itself is not wrapped: yaw errors are taken on the unwrapped angle.)
#[inline(always)]
pub fn wrap_angle<T: Real>(a: T) -> T {
    let pi = T::c(std::f64::consts::PI);
    let two_pi = T::c(std::f64::consts::TAU);
    if a >= -pi && a < pi {
        a
    } else {
        a - two_pi * ((a + pi) / two_pi).floor()
    }
}
