// disturbance.wgsl: twin of src/instances/disturbance.rs, the gust, Dryden turbulence and
// sensor noise of one scenario instance.

// The Philox block of the turbulence draws (blocks 0, 1, 2 are the sensor noise's).
const TURBULENCE_BLOCK: u32 = 3u;

// The Dryden filter states (y1, y2 per axis) and this step's sensor noise.
var<private> dry_y1: vec3<f32>;
var<private> dry_y2: vec3<f32>;
var<private> noisy: bool;
var<private> n_pos: vec3<f32>;
var<private> n_eul: vec3<f32>;
var<private> n_vel: vec3<f32>;
var<private> n_rate: vec3<f32>;
// Per loop, true error - measured error (src/sim/setup.rs noise_in_errors).
var<private> off_a: vec3<f32>;
var<private> off_b: vec3<f32>;

// Disturbance::step for step k at time t: the body force held over the step (pl_force) and
// the noise on the measured states; advances the turbulence.
fn disturbance(k: u32, t: f32) {
    let e = &inst;
    let flags = (*e).flags;
    pl_force = pl_wind;
    let key = vec2<u32>((*e).key0, (*e).key1);
    if ((flags & (F_GUST | F_TURBULENCE)) != 0u) {
        var force = vec3<f32>(0.0);
        if ((flags & F_GUST) != 0u) {
            let t0 = (*e).gust_start;
            let len = (*e).gust_length;
            if (t >= t0 && t <= t0 + len) {
                // a/2 (1 - cos(2 pi s)) = a sin^2(pi s): sin sees [0, pi] only.
                let s = sin(PI * ((t - t0) / len));
                force = ((*e).gust_amplitude * s * s) * (*e).gust_dir.xyz;
            }
        }
        if ((flags & F_TURBULENCE) != 0u) {
            force = force + (*e).dryden_w1.xyz * dry_y1 + (*e).dryden_w2.xyz * dry_y2;
            let n = normals4(vec4<u32>(k, TURBULENCE_BLOCK, 0u, 0u), key).xyz;
            // DrydenFilter::advance with a = 1 - lag: y2 <- a y2 + (1 - a) y1,
            // y1 <- a y1 + drive n, written on the small lag (a is close to 1 in f32).
            let lag = (*e).dryden_lag.xyz;
            let y1 = dry_y1;
            dry_y2 = dry_y2 + lag * (y1 - dry_y2);
            dry_y1 = (y1 - lag * y1) + (*e).dryden_drive.xyz * n;
        }
        pl_force = pl_wind + force;
    }
    noisy = (flags & F_NOISE) != 0u;
    if (DISTURBED && noisy) {
        let a = normals4(vec4<u32>(k, 0u, 0u, 0u), key);
        let b = normals4(vec4<u32>(k, 1u, 0u, 0u), key);
        let c = normals4(vec4<u32>(k, 2u, 0u, 0u), key);
        n_pos = (*e).noise_pos.xyz * a.xyz;
        n_eul = (*e).noise_eul.xyz * vec3<f32>(a.w, b.x, b.y);
        n_vel = (*e).noise_vel.xyz * vec3<f32>(b.z, b.w, c.x);
        n_rate = (*e).noise_rate.xyz * c.yzw;
        off_a = vec3<f32>(n_pos.x, n_pos.y, P.altitude_sign * n_pos.z);
        off_b = n_eul;
    }
}

// What the controllers measure at a state.
fn measured(s: Plant) -> Plant {
    return Plant(s.pos + n_pos, s.eul + n_eul, s.vel + n_vel, s.rate + n_rate);
}
