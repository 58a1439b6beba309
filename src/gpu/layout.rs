//! `#[repr(C)]` [`bytemuck::Pod`] twins of every struct `shaders/layout.wgsl` shares with
//! the host. Sizes and offsets are asserted at compile time here and checked against the
//! shader's own layout (reflected with naga) by `layout_matches_shader` in
//! tests/it/gpu_layout.rs.
//!
//! WGSL rules that shape them: `vec4<f32>` is 16-byte aligned (written as `[f32; 4]` placed at
//! multiples of 16), `f32`/`u32` are 4-byte aligned, and a struct's size is rounded up to
//! its alignment (16 for all of these).

use crate::sim::envelope::{Envelope, ENVELOPE_WINDOWS};
use bytemuck::{Pod, Zeroable};
use std::mem::{offset_of, size_of};

/// Written by the shader into [`Output::magic`]: an output without it was never overwritten.
pub const OUT_MAGIC: u32 = 0x51D0_C0DE;
/// Floats per genome in the genome buffer.
pub const GENOME_FLOATS: usize = crate::model::controller::GENOME_LEN;
/// Invocations per workgroup (`@workgroup_size` in the shader).
pub const WORKGROUP_SIZE: u32 = 64;

/// The uniform: run settings shared by every invocation of a chunk (the plant constants are
/// per instance, in [`InstanceEntry`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct Params {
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
    /// Genomes in this chunk (the grid's x).
    pub n_genomes: u32,
    /// Scenario instances (the grid's y).
    pub n_instances: u32,
    pub samples_per_dispatch: u32,
    /// Always 1.0: multiplied into Kahan sums so compilers cannot fold the compensation.
    pub one: f32,
    /// 0: kinematic output rates, 1: body-frame states (reading.rates).
    pub rates: u32,
    /// The step-response definition (`ResponseLevels` in f32).
    pub rise_low: f32,
    pub rise_high: f32,
    pub settling_band: f32,
    /// Slots of each pair's delay ring (the batch's longest delay + 1; 0 without a delay).
    pub ring_len: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// [`Params::feedforward`]: f_t without / with the hover thrust m g added.
pub const FEEDFORWARD_OFF: u32 = 0;
pub const FEEDFORWARD_ON: u32 = 1;
/// [`Params::mixing`] of [`OuterMixing`](crate::sim::physics::OuterMixing).
pub const MIXING_EXACT_INVERSE: u32 = 0;
pub const MIXING_PAPER_EQ15: u32 = 1;
/// [`Params::outer_thrust`] of [`OuterThrust`](crate::sim::physics::OuterThrust).
pub const OUTER_THRUST_LIVE: u32 = 0;
pub const OUTER_THRUST_HOVER: u32 = 1;
/// [`Params::derivative`] of [`Derivative`](crate::sim::physics::Derivative).
pub const DERIVATIVE_MEASURED_RATE: u32 = 0;
pub const DERIVATIVE_ERROR_DIFFERENCE: u32 = 1;
/// [`Params::rates`] of [`RateSource`](crate::sim::physics::RateSource).
pub const RATES_KINEMATIC: u32 = 0;
pub const RATES_BODY_STATES: u32 = 1;

/// Bits of [`InstanceEntry::flags`]: which disturbance paths an instance runs.
pub const F_GUST: u32 = 1;
pub const F_TURBULENCE: u32 = 2;
pub const F_NOISE: u32 = 4;
pub const F_ROTORS: u32 = 8;
pub const F_MOTOR_LAG: u32 = 16;

/// The envelope's "no sample yet" bounds: `high` starts at -ENVELOPE_UNSET, `low` at
/// +ENVELOPE_UNSET (the host reads them as -inf and +inf, as the CPU's accumulator starts).
pub const ENVELOPE_UNSET: f32 = f32::MAX;

/// One row of the instance table: the flown plant, reference, initial state, disturbances
/// and controller period of a scenario instance (see the shader's comments).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct InstanceEntry {
    pub gyro: [f32; 4],
    pub inv_i: [f32; 4],
    pub wind_force: [f32; 4],
    pub wind_torque: [f32; 4],
    pub init_pos: [f32; 4],
    pub init_eul: [f32; 4],
    pub init_vel: [f32; 4],
    pub init_rate: [f32; 4],
    pub step_size: [f32; 4],
    pub gust_dir: [f32; 4],
    pub dryden_lag: [f32; 4],
    pub dryden_drive: [f32; 4],
    pub dryden_w1: [f32; 4],
    pub dryden_w2: [f32; 4],
    pub noise_pos: [f32; 4],
    pub noise_eul: [f32; 4],
    pub noise_vel: [f32; 4],
    pub noise_rate: [f32; 4],
    /// `Instance::loop_gain` of the loops x, y, z and phi, theta, psi.
    pub loop_gain_a: [f32; 4],
    pub loop_gain_b: [f32; 4],
    /// The step response's measure of x, y, altitude, psi ([`response_measure`]).
    pub response_scale: [f32; 4],
    pub response_origin: [f32; 4],
    pub inv_mass: f32,
    pub gust_amplitude: f32,
    pub gust_start: f32,
    pub gust_length: f32,
    pub ctrl_half_dt: f32,
    pub ctrl_inv_dt: f32,
    pub rotor_b: f32,
    pub rotor_bl: f32,
    pub rotor_d: f32,
    pub rotor_inv_b: f32,
    pub rotor_inv_bl: f32,
    pub rotor_inv_d: f32,
    pub rotor_max_sq: f32,
    pub motor_decay: f32,
    pub motor_mean: f32,
    pub code: u32,
    pub steps: u32,
    pub stride: u32,
    pub osc_from: u32,
    pub flags: u32,
    pub key0: u32,
    pub key1: u32,
    /// The delayed loop (0 = x .. 5 = psi) and its delay in controller updates (0: none).
    pub delay_loop: u32,
    pub delay_periods: u32,
    /// The envelope's first sample and samples per window (src/sim/envelope.rs).
    pub env_from: u32,
    pub env_len: u32,
    pub _pad0: u32,
    pub _pad1: u32,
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
    pub held_a: [f32; 4],
    pub held_b: [f32; 4],
    pub held_sp: [f32; 4],
    pub up_a: [f32; 4],
    pub up_b: [f32; 4],
    pub osc_a: [f32; 4],
    pub osc_b: [f32; 4],
    pub dry_y1: [f32; 4],
    pub dry_y2: [f32; 4],
    pub motor: [f32; 4],
    pub sample: u32,
    pub diverged: u32,
    pub initialized: u32,
    pub dispatches: u32,
}

/// The step-response accumulators of one (genome, instance) pair, kept between dispatches and
/// read back: vec4s per axis (x, y, altitude, psi), `max_u_a` / `max_u_b` per loop (x, y, z /
/// phi, theta, psi). They hold [`crate::sim::response::ResponseAcc`]'s quantities in fewer
/// values (shaders/response.wgsl says how); [`ResponseState::totals`] recovers them.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct ResponseState {
    /// UNSET, then the lower level's crossing time, then (the upper level crossed) the rise time.
    pub rise: [f32; 4],
    /// The time of the sample after the last one outside the settling band (0: none).
    pub settle: [f32; 4],
    /// The largest progress f, the time of its first sample, and the smallest f.
    pub peak: [f32; 4],
    pub peak_t: [f32; 4],
    pub low: [f32; 4],
    /// Kahan sum of e^2 and its carry.
    pub sq: [f32; 4],
    pub sq_c: [f32; 4],
    /// e at the last sample.
    pub end: [f32; 4],
    pub max_u_a: [f32; 4],
    pub max_u_b: [f32; 4],
    /// Samples with some rotor outside its limits.
    pub saturated: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// The step response's measure of an instance (`InstanceEntry::response_scale` and
/// `response_origin`) from its errors at t = 0: the progress is f = origin - e * scale, with
/// (1 / e_0, 1) where e_0 != 0 (ResponseAcc's f = 1 - e / e_0) and (-1, 0) elsewhere (f = e,
/// so that the peak and the low give the largest |e| on every axis).
pub fn response_measure(e0: [f32; 4]) -> ([f32; 4], [f32; 4]) {
    let stepped = |e: f32| e != 0.0;
    (
        e0.map(|e| if stepped(e) { 1.0 / e } else { -1.0 }),
        e0.map(|e| if stepped(e) { 1.0 } else { 0.0 }),
    )
}

impl ResponseState {
    /// The accumulators in f64 after `samples` samples of the instance `e` (its measure), run
    /// with the uniform `p` (its step and upper rise level).
    pub fn totals(
        &self,
        e: &InstanceEntry,
        p: &Params,
        samples: u32,
    ) -> crate::sim::response::ResponseTotals {
        let (dt, rise_high) = (p.dt, p.rise_high);
        let d = |v: [f32; 4]| v.map(f64::from);
        let (scale, origin) = (d(e.response_scale), d(e.response_origin));
        let (peak, low) = (d(self.peak), d(self.low));
        // `settle` past the last sample's time: the last sample was outside the band.
        let after_last = (f64::from(samples.max(1)) - 0.5) * f64::from(dt);
        let (a, b) = (self.max_u_a, self.max_u_b);
        crate::sim::response::ResponseTotals {
            inv: std::array::from_fn(|i| if origin[i] == 1.0 { scale[i] } else { 0.0 }),
            rise: std::array::from_fn(|i| {
                (self.peak[i] >= rise_high).then_some(f64::from(self.rise[i]))
            }),
            settling: d(self.settle).map(|s| (s < after_last).then_some(s)),
            peak,
            peak_t: d(self.peak_t),
            low,
            max_err: std::array::from_fn(|i| {
                (peak[i] - origin[i]).max(origin[i] - low[i]) / scale[i].abs()
            }),
            sq: std::array::from_fn(|i| self.sq[i] as f64 - self.sq_c[i] as f64),
            end: d(self.end),
            max_u: [a[0], a[1], a[2], b[0], b[1], b[2]].map(f64::from),
            saturated: self.saturated as f64,
        }
    }
}

/// The error envelope of one (genome, instance) pair (`EnvelopeAcc` of src/sim/envelope.rs,
/// one lane), kept between dispatches and read back: per window, vec4s of the loops x, y, z
/// (`_a`) and phi, theta, psi (`_b`), the fourth component unused.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct EnvelopeState {
    pub high_a: [[f32; 4]; ENVELOPE_WINDOWS],
    pub high_b: [[f32; 4]; ENVELOPE_WINDOWS],
    pub low_a: [[f32; 4]; ENVELOPE_WINDOWS],
    pub low_b: [[f32; 4]; ENVELOPE_WINDOWS],
}

impl EnvelopeState {
    /// The envelope in f64, the unreached windows' bounds as -inf / +inf.
    pub fn envelope(&self) -> Envelope {
        let six = |a: [f32; 4], b: [f32; 4], unset: f32, inf: f64| -> [f64; 6] {
            [a[0], a[1], a[2], b[0], b[1], b[2]].map(|v| if v == unset { inf } else { v as f64 })
        };
        Envelope {
            high: std::array::from_fn(|w| {
                six(
                    self.high_a[w],
                    self.high_b[w],
                    -ENVELOPE_UNSET,
                    f64::NEG_INFINITY,
                )
            }),
            low: std::array::from_fn(|w| {
                six(self.low_a[w], self.low_b[w], ENVELOPE_UNSET, f64::INFINITY)
            }),
        }
    }
}

/// What comes back to the host for one (genome, instance) pair: Kahan sums (sum and carry) of
/// the costs, the oscillation sums, the samples taken, the divergence flag, the magic word
/// and the dispatch count.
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
    pub osc_a: [f32; 4],
    pub osc_b: [f32; 4],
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
    /// The oscillation sums (squared control differences) of the six loops.
    pub fn oscillation_sums(&self) -> [f64; 6] {
        let (a, b) = (self.osc_a, self.osc_b);
        [a[0], a[1], a[2], b[0], b[1], b[2]].map(f64::from)
    }
}

fn split6(a: [f32; 4], b: [f32; 4], ca: [f32; 4], cb: [f32; 4]) -> [f64; 6] {
    let s = [a[0], a[1], a[2], b[0], b[1], b[2]];
    let c = [ca[0], ca[1], ca[2], cb[0], cb[1], cb[2]];
    std::array::from_fn(|i| s[i] as f64 - c[i] as f64)
}

/// (name, size, members as (name, offset)) of one struct.
#[cfg(feature = "testing")]
pub type StructLayout = (&'static str, usize, Vec<(&'static str, usize)>);

/// (name, size) of every shared struct, and (struct, member, offset) of every member, as the
/// host lays them out: the layout test compares these with the shader's.
#[cfg(feature = "testing")]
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
            members!(Params; gravity, dt, half_dt, sixth_dt, inv_dt, mass, hover_thrust,
                min_thrust, altitude_sign, max_position, max_velocity, max_tilt, max_rate,
                feedforward, mixing, outer_thrust, derivative, n_genomes, n_instances,
                samples_per_dispatch, one, rates, rise_low, rise_high, settling_band, ring_len,
                _pad1, _pad2),
        ),
        (
            "InstanceEntry",
            size_of::<InstanceEntry>(),
            members!(InstanceEntry; gyro, inv_i, wind_force, wind_torque, init_pos, init_eul,
                init_vel, init_rate, step_size, gust_dir, dryden_lag, dryden_drive, dryden_w1,
                dryden_w2, noise_pos, noise_eul, noise_vel, noise_rate, loop_gain_a,
                loop_gain_b, response_scale, response_origin, inv_mass,
                gust_amplitude, gust_start, gust_length, ctrl_half_dt, ctrl_inv_dt, rotor_b,
                rotor_bl, rotor_d, rotor_inv_b, rotor_inv_bl, rotor_inv_d, rotor_max_sq,
                motor_decay, motor_mean, code, steps, stride, osc_from, flags, key0, key1,
                delay_loop, delay_periods, env_from, env_len, _pad0, _pad1),
        ),
        (
            "State",
            size_of::<State>(),
            members!(State; pos, eul, vel, rate, pos_c, eul_c, vel_c, rate_c, ei_a, ei_b,
                ei_ca, ei_cb, ep_a, ep_b, itae_a, itae_b, itae_ca, itae_cb, usqr_a, usqr_b,
                usqr_ca, usqr_cb, held_a, held_b, held_sp, up_a, up_b, osc_a, osc_b, dry_y1,
                dry_y2, motor, sample, diverged, initialized, dispatches),
        ),
        (
            "ResponseState",
            size_of::<ResponseState>(),
            members!(ResponseState; rise, settle, peak, peak_t, low, sq, sq_c, end, max_u_a,
                max_u_b, saturated, _pad0, _pad1, _pad2),
        ),
        (
            "EnvelopeState",
            size_of::<EnvelopeState>(),
            members!(EnvelopeState; high_a, high_b, low_a, low_b),
        ),
        (
            "Output",
            size_of::<Output>(),
            members!(Output; itae_a, itae_b, itae_ca, itae_cb, usqr_a, usqr_b, usqr_ca,
                usqr_cb, osc_a, osc_b, sample, diverged, magic, dispatches),
        ),
    ]
}

// Compile-time layout checks (the shader's sizes: multiples of 16, vec4s at multiples of 16).
const _: () = {
    assert!(size_of::<Params>() == 112);
    assert!(offset_of!(Params, rise_low) == 88);
    assert!(offset_of!(Params, settling_band) == 96);
    assert!(offset_of!(Params, gravity) == 0);
    assert!(offset_of!(Params, max_rate) == 48);
    assert!(offset_of!(Params, feedforward) == 52);
    assert!(offset_of!(Params, samples_per_dispatch) == 76);
    assert!(offset_of!(Params, rates) == 84);

    assert!(offset_of!(Params, ring_len) == 100);

    assert!(size_of::<InstanceEntry>() == 29 * 16);
    assert!(offset_of!(InstanceEntry, noise_rate) == 17 * 16);
    assert!(offset_of!(InstanceEntry, loop_gain_b) == 19 * 16);
    assert!(offset_of!(InstanceEntry, response_origin) == 21 * 16);
    assert!(offset_of!(InstanceEntry, inv_mass) == 22 * 16);
    assert!(offset_of!(InstanceEntry, code) == 22 * 16 + 60);
    assert!(offset_of!(InstanceEntry, key1) == 22 * 16 + 84);
    assert!(offset_of!(InstanceEntry, env_len) == 22 * 16 + 100);

    assert!(size_of::<EnvelopeState>() == 16 * 16);
    assert!(offset_of!(EnvelopeState, low_a) == 8 * 16);

    assert!(size_of::<State>() == 32 * 16 + 16);
    assert!(offset_of!(State, usqr_cb) == 21 * 16);
    assert!(offset_of!(State, dry_y2) == 30 * 16);
    assert!(offset_of!(State, motor) == 31 * 16);
    assert!(offset_of!(State, sample) == 32 * 16);
    assert!(offset_of!(State, dispatches) == 32 * 16 + 12);

    assert!(size_of::<ResponseState>() == 11 * 16);
    assert!(offset_of!(ResponseState, low) == 4 * 16);
    assert!(offset_of!(ResponseState, max_u_b) == 9 * 16);
    assert!(offset_of!(ResponseState, saturated) == 10 * 16);

    assert!(size_of::<Output>() == 10 * 16 + 16);
    assert!(offset_of!(Output, usqr_cb) == 7 * 16);
    assert!(offset_of!(Output, osc_b) == 9 * 16);
    assert!(offset_of!(Output, sample) == 10 * 16);
    assert!(offset_of!(Output, magic) == 10 * 16 + 8);
    assert!(offset_of!(Output, dispatches) == 10 * 16 + 12);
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

    /// Axes: x stepped by 2 and settled, y stepped by -1 but never past the upper level and
    /// outside the band at the end, z unstepped (f = e), psi stepped with both crossings.
    #[test]
    fn response_totals_recover_the_accumulators() {
        let (scale, origin) = response_measure([2.0, -1.0, 0.0, 0.5]);
        assert_eq!(scale, [0.5, -1.0, -1.0, 2.0]);
        assert_eq!(origin, [1.0, 1.0, 0.0, 1.0]);
        let e = InstanceEntry {
            response_scale: scale,
            response_origin: origin,
            ..InstanceEntry::zeroed()
        };
        let p = Params {
            dt: 0.01,
            rise_high: 0.9,
            ..Params::zeroed()
        };
        let samples = 101;
        let r = ResponseState {
            // x: the rise time; y: only the lower crossing; psi: the rise time.
            rise: [0.25, 0.4, 0.0, 0.125],
            // y: the sample after the last one, 101 x 0.01 s: outside at the end.
            settle: [0.5, 1.01, 0.0, 0.75],
            peak: [1.05, 0.8, 0.3, 0.9],
            peak_t: [0.6, 0.9, 0.2, 0.8],
            low: [-0.1, 0.0, -0.7, 0.0],
            sq: [4.0, 2.0, 1.0, 0.5],
            sq_c: [0.5, 0.0, 0.0, 0.0],
            end: [0.01, -0.3, 0.2, 0.0],
            max_u_a: [1.0, 2.0, 3.0, 0.0],
            max_u_b: [4.0, 5.0, 6.0, 0.0],
            saturated: 7,
            ..ResponseState::zeroed()
        };
        let t = r.totals(&e, &p, samples);
        assert_eq!(t.inv, [0.5, -1.0, 0.0, 2.0]);
        assert_eq!(
            t.rise,
            [Some(0.25), None, None, Some(0.125)].map(|v| v.map(|x: f32| x as f64))
        );
        assert_eq!(t.settling[0], Some(0.5f32 as f64));
        assert_eq!(t.settling[1], None);
        // |e| = |1 - f| |e_0|: x (1 - (-0.1)) 2, y (1 - 0) 1, z max(0.3, 0.7), psi 1 x 0.5.
        let want = [1.1 * 2.0, 1.0, 0.7, 0.5];
        for (got, want) in t.max_err.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{:?} vs {want:?}", t.max_err);
        }
        assert_eq!(t.sq[0], 3.5);
        assert_eq!(t.max_u, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(t.saturated, 7.0);
        let resp = t.response(samples, true);
        assert!(
            resp.axes[2].step.is_none(),
            "an unstepped axis has no step figures"
        );
        let x = resp.axes[0].step.expect("x is stepped");
        assert!((x.overshoot_pct - 5.0).abs() < 1e-4 && (x.undershoot_pct - 10.0).abs() < 1e-4);
    }
}
