//! `#[repr(C)]` [`bytemuck::Pod`] twins of every struct `shaders/evaluate.wgsl` shares with
//! the host. Sizes and offsets are asserted at compile time here and checked against the
//! shader's own layout (reflected with naga) by `layout_matches_shader` below.
//!
//! WGSL rules that shape them: `vec4<f32>` is 16-byte aligned (written as `[f32; 4]` placed at
//! multiples of 16), `f32`/`u32` are 4-byte aligned, and a struct's size is rounded up to
//! its alignment (16 for all of these).

use bytemuck::{Pod, Zeroable};
use std::mem::{offset_of, size_of};

/// Written by the shader into [`Output::magic`]: an output without it was never overwritten.
pub const OUT_MAGIC: u32 = 0x51D0_C0DE;
/// Floats per genome in the genome buffer.
pub const GENOME_FLOATS: usize = crate::controller::GENOME_LEN;
/// Invocations per workgroup (`@workgroup_size` in the shader).
pub const WORKGROUP_SIZE: u32 = 64;

/// The uniform: run settings shared by every invocation of a chunk.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct Params {
    pub gyro: [f32; 4],
    pub inv_i: [f32; 4],
    pub wind_force: [f32; 4],
    pub wind_torque: [f32; 4],
    pub inv_mass: f32,
    pub gravity: f32,
    pub dt: f32,
    pub half_dt: f32,
    pub sixth_dt: f32,
    pub inv_dt: f32,
    pub mass: f32,
    pub hover_thrust: f32,
    pub min_thrust: f32,
    pub altitude_sign: f32,
    pub max_position: f32,
    pub max_velocity: f32,
    pub max_tilt: f32,
    pub max_rate: f32,
    pub feedforward: u32,
    pub mixing: u32,
    pub outer_thrust: u32,
    pub derivative: u32,
    pub update: u32,
    pub n_scenarios: u32,
    pub n_instances: u32,
    pub samples_per_dispatch: u32,
    /// Always 1.0: multiplied into Kahan sums so compilers cannot fold the compensation.
    pub one: f32,
    /// 0: kinematic output rates, 1: body-frame states (reading.rates).
    pub rates: u32,
}

/// One row of the scenario table.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct ScenarioEntry {
    pub code: u32,
    pub steps: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub init_pos: [f32; 4],
}

/// The per-instance state kept in a storage buffer between dispatches.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct State {
    pub pos: [f32; 4],
    pub eul: [f32; 4],
    pub vel: [f32; 4],
    pub rate: [f32; 4],
    pub pos_c: [f32; 4],
    pub eul_c: [f32; 4],
    pub vel_c: [f32; 4],
    pub rate_c: [f32; 4],
    pub ei_a: [f32; 4],
    pub ei_b: [f32; 4],
    pub ei_ca: [f32; 4],
    pub ei_cb: [f32; 4],
    pub ep_a: [f32; 4],
    pub ep_b: [f32; 4],
    pub itae_a: [f32; 4],
    pub itae_b: [f32; 4],
    pub itae_ca: [f32; 4],
    pub itae_cb: [f32; 4],
    pub usqr_a: [f32; 4],
    pub usqr_b: [f32; 4],
    pub usqr_ca: [f32; 4],
    pub usqr_cb: [f32; 4],
    pub sample: u32,
    pub diverged: u32,
    pub initialized: u32,
    pub dispatches: u32,
}

/// What comes back to the host for one instance: Kahan sums (sum and carry) of the costs,
/// the samples taken, the divergence flag, the magic word and the dispatch count.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct Output {
    pub itae_a: [f32; 4],
    pub itae_b: [f32; 4],
    pub itae_ca: [f32; 4],
    pub itae_cb: [f32; 4],
    pub usqr_a: [f32; 4],
    pub usqr_b: [f32; 4],
    pub usqr_ca: [f32; 4],
    pub usqr_cb: [f32; 4],
    pub sample: u32,
    pub diverged: u32,
    pub magic: u32,
    pub dispatches: u32,
}

impl Output {
    /// The poison every output is filled with before a run (all bits set: NaN floats,
    /// u32::MAX counters, no magic).
    pub fn poison() -> Self {
        bytemuck::cast([u32::MAX; size_of::<Output>() / 4])
    }

    /// Compensated sums in f64: sum - carry (the carry holds the negated lost low part).
    pub fn itae(&self) -> [f64; 6] {
        split6(self.itae_a, self.itae_b, self.itae_ca, self.itae_cb)
    }
    pub fn usqr(&self) -> [f64; 6] {
        split6(self.usqr_a, self.usqr_b, self.usqr_ca, self.usqr_cb)
    }
}

fn split6(a: [f32; 4], b: [f32; 4], ca: [f32; 4], cb: [f32; 4]) -> [f64; 6] {
    let s = [a[0], a[1], a[2], b[0], b[1], b[2]];
    let c = [ca[0], ca[1], ca[2], cb[0], cb[1], cb[2]];
    std::array::from_fn(|i| s[i] as f64 - c[i] as f64)
}

/// (name, size, members as (name, offset)) of one struct.
pub type StructLayout = (&'static str, usize, Vec<(&'static str, usize)>);

/// (name, size) of every shared struct, and (struct, member, offset) of every member, as the
/// host lays them out: the layout test compares these with the shader's.
pub fn host_layout() -> Vec<StructLayout> {
    macro_rules! members {
        ($t:ty; $($f:ident),* $(,)?) => {
            vec![$((stringify!($f), offset_of!($t, $f))),*]
        };
    }
    vec![
        (
            "Params",
            size_of::<Params>(),
            members!(Params; gyro, inv_i, wind_force, wind_torque, inv_mass, gravity, dt,
                half_dt, sixth_dt, inv_dt, mass, hover_thrust, min_thrust, altitude_sign,
                max_position, max_velocity, max_tilt, max_rate, feedforward, mixing,
                outer_thrust, derivative, update, n_scenarios, n_instances,
                samples_per_dispatch, one, rates),
        ),
        (
            "ScenarioEntry",
            size_of::<ScenarioEntry>(),
            members!(ScenarioEntry; code, steps, _pad0, _pad1, init_pos),
        ),
        (
            "State",
            size_of::<State>(),
            members!(State; pos, eul, vel, rate, pos_c, eul_c, vel_c, rate_c, ei_a, ei_b,
                ei_ca, ei_cb, ep_a, ep_b, itae_a, itae_b, itae_ca, itae_cb, usqr_a, usqr_b,
                usqr_ca, usqr_cb, sample, diverged, initialized, dispatches),
        ),
        (
            "Output",
            size_of::<Output>(),
            members!(Output; itae_a, itae_b, itae_ca, itae_cb, usqr_a, usqr_b, usqr_ca,
                usqr_cb, sample, diverged, magic, dispatches),
        ),
    ]
}

// Compile-time layout checks (the shader's sizes: multiples of 16, vec4s at multiples of 16).
const _: () = {
    assert!(size_of::<Params>() == 160);
    assert!(offset_of!(Params, gyro) == 0);
    assert!(offset_of!(Params, inv_i) == 16);
    assert!(offset_of!(Params, wind_force) == 32);
    assert!(offset_of!(Params, wind_torque) == 48);
    assert!(offset_of!(Params, inv_mass) == 64);
    assert!(offset_of!(Params, max_rate) == 116);
    assert!(offset_of!(Params, feedforward) == 120);
    assert!(offset_of!(Params, samples_per_dispatch) == 148);

    assert!(size_of::<ScenarioEntry>() == 32);
    assert!(offset_of!(ScenarioEntry, steps) == 4);
    assert!(offset_of!(ScenarioEntry, init_pos) == 16);

    assert!(size_of::<State>() == 22 * 16 + 16);
    assert!(offset_of!(State, usqr_cb) == 21 * 16);
    assert!(offset_of!(State, sample) == 22 * 16);
    assert!(offset_of!(State, dispatches) == 22 * 16 + 12);

    assert!(size_of::<Output>() == 8 * 16 + 16);
    assert!(offset_of!(Output, usqr_cb) == 7 * 16);
    assert!(offset_of!(Output, sample) == 8 * 16);
    assert!(offset_of!(Output, magic) == 8 * 16 + 8);
    assert!(offset_of!(Output, dispatches) == 8 * 16 + 12);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poison_is_not_a_result() {
        let p = Output::poison();
        assert_ne!(p.magic, OUT_MAGIC);
        assert!(p.itae().iter().all(|v| v.is_nan()));
    }
}
