//! Counts the floating-point operations of one closed-loop step, per update mode, by running
//! the simulator's own generic source on a counting number type (so the count cannot drift
//! from the code). Used by docs/performance.md:
//!
//!     cargo run --release --example op_count
//!
//! Counts one genome (one lane). "Special" = exp, ln, pow, sin_cos (one call each); the NLPID
//! terms take exp(mu b^2) (`exp_base`: base e here, base 2 on the f32 types) unless k2 = 0 and
//! |b|^alpha (`powf_pos`) unless alpha = 1.

// The operators count (a `+=` on a counter) and then compute.
#![allow(clippy::suspicious_arithmetic_impl)]

use quadtune::model::scenario::Scenario;
use quadtune::num::{Mask, Real};
use quadtune::sim::physics::{ControlUpdate, Physics};
use quadtune::sim::{RunSetup, RunState};
use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

#[derive(Default, Debug, Clone, Copy)]
struct Counts {
    add: u64,
    mul: u64,
    div: u64,
    other: u64, // abs, neg, min, max, floor, compare, select
    exp: u64,
    ln: u64,
    pow: u64,
    sin_cos: u64,
}

thread_local!(static C: RefCell<Counts> = RefCell::new(Counts::default()));
fn tick(f: impl Fn(&mut Counts)) {
    C.with(|c| f(&mut c.borrow_mut()));
}

#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
struct N(f64);

macro_rules! op {
    ($tr:ident, $f:ident, $op:tt, $field:ident) => {
        impl $tr for N {
            type Output = N;
            fn $f(self, o: N) -> N {
                tick(|c| c.$field += 1);
                N(self.0 $op o.0)
            }
        }
    };
}
op!(Add, add, +, add);
op!(Sub, sub, -, add);
op!(Mul, mul, *, mul);
op!(Div, div, /, div);
impl Neg for N {
    type Output = N;
    fn neg(self) -> N {
        tick(|c| c.other += 1);
        N(-self.0)
    }
}
impl AddAssign for N {
    fn add_assign(&mut self, o: N) {
        *self = *self + o;
    }
}

impl Real for N {
    type Mask = bool;
    const LANES: usize = 1;
    fn c(v: f64) -> Self {
        N(v)
    }
    fn lane(self, _: usize) -> f64 {
        self.0
    }
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        N(f(0))
    }
    fn abs(self) -> Self {
        tick(|c| c.other += 1);
        N(self.0.abs())
    }
    fn copysign(self, sign: Self) -> Self {
        tick(|c| c.other += 1);
        N(self.0.copysign(sign.0))
    }
    fn floor(self) -> Self {
        tick(|c| c.other += 1);
        N(self.0.floor())
    }
    fn min(self, o: Self) -> Self {
        tick(|c| c.other += 1);
        N(self.0.min(o.0))
    }
    fn max(self, o: Self) -> Self {
        tick(|c| c.other += 1);
        N(self.0.max(o.0))
    }
    fn exp(self) -> Self {
        tick(|c| c.exp += 1);
        N(self.0.exp())
    }
    fn ln(self) -> Self {
        tick(|c| c.ln += 1);
        N(self.0.ln())
    }
    fn powf_pos(self, alpha: Self) -> Self {
        tick(|c| c.pow += 1);
        N(self.0.powf(alpha.0))
    }
    fn sin_cos(self) -> (Self, Self) {
        tick(|c| c.sin_cos += 1);
        let (s, c) = self.0.sin_cos();
        (N(s), N(c))
    }
    fn lt(self, o: Self) -> bool {
        tick(|c| c.other += 1);
        self.0 < o.0
    }
    fn le(self, o: Self) -> bool {
        tick(|c| c.other += 1);
        self.0 <= o.0
    }
    fn eq(self, o: Self) -> bool {
        tick(|c| c.other += 1);
        self.0 == o.0
    }
    fn finite(self) -> bool {
        tick(|c| c.other += 1);
        self.0.is_finite()
    }
    fn select(m: bool, a: Self, b: Self) -> Self {
        tick(|c| c.other += 1);
        if m.all() {
            a
        } else {
            b
        }
    }
}

fn main() {
    let genome = quadtune::model::paper::nlpid_gains().genome();
    println!(
        "| mode | add/sub | mul | div | other | exp | ln | pow | sin_cos | flops (add+mul+div) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for update in [ControlUpdate::Zoh, ControlUpdate::EveryStage] {
        let mut p = Physics::default();
        p.reading.control_update = update;
        p.sim.horizon = Some(1.0);
        let su = RunSetup::<N>::new(&p, &genome, Scenario::Step);
        let mut st = RunState::new(&su);
        // Warm past the first sample (its special cases), then count ten steps.
        st.advance(&su, 5, &mut |_, _, _| {});
        C.with(|c| *c.borrow_mut() = Counts::default());
        st.advance(&su, 10, &mut |_, _, _| {});
        let c = C.with(|c| *c.borrow());
        let per = |v: u64| v as f64 / 10.0;
        println!(
            "| {update:?} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            per(c.add),
            per(c.mul),
            per(c.div),
            per(c.other),
            per(c.exp),
            per(c.ln),
            per(c.pow),
            per(c.sin_cos),
            per(c.add + c.mul + c.div)
        );
    }
}
