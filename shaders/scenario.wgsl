// scenario.wgsl: twin of src/model/scenario.rs, the reference signals.

// The circle's and the helix's angular rate (0.1 pi rad/s) and start time (s).
const CIRCLE_RATE: f32 = 0.314159265358979323846;
const CIRCLE_START: f32 = 5.0;
// The helix's climb rate, m/s (z = HELIX_CLIMB_RATE t).
const HELIX_CLIMB_RATE: f32 = 0.2;
// The square's steps, s: x = u(t - SQUARE_X_ON) - u(t - SQUARE_X_OFF), y likewise.
const SQUARE_X_ON: f32 = 10.0;
const SQUARE_X_OFF: f32 = 50.0;
const SQUARE_Y_ON: f32 = 30.0;
const SQUARE_Y_OFF: f32 = 70.0;

// InstanceEntry::code: Scenario::code.
const SCENARIO_STEP: u32 = 0u;
const SCENARIO_CIRCLE: u32 = 1u;
const SCENARIO_HELIX: u32 = 2u;
const SCENARIO_SQUARE: u32 = 3u;

struct Reference {
    value: vec4<f32>, // x, y, altitude, psi
    rate: vec4<f32>,
}

fn step_at(t: f32, t0: f32) -> f32 {
    return select(0.0, 1.0, t >= t0);
}

fn reference(t: f32) -> Reference {
    if (inst.code == SCENARIO_STEP) {
        return Reference(inst.step_size, vec4<f32>(0.0));
    }
    if (SQUARE && inst.code == SCENARIO_SQUARE) {
        return Reference(
            vec4<f32>(
                step_at(t, SQUARE_X_ON) - step_at(t, SQUARE_X_OFF),
                step_at(t, SQUARE_Y_ON) - step_at(t, SQUARE_Y_OFF),
                1.0,
                1.0,
            ),
            vec4<f32>(0.0),
        );
    }
    if (!CURVED) {
        return Reference(inst.step_size, vec4<f32>(0.0)); // not reached: no curve in the set
    }
    // SCENARIO_CIRCLE and SCENARIO_HELIX.
    var x = 0.0;
    var y = 0.0;
    var dx = 0.0;
    var dy = 0.0;
    if (t >= CIRCLE_START) {
        let w = CIRCLE_RATE;
        // Wrapped: GPU sin / cos are only accurate on [-pi, pi].
        let ph = wrap_angle(w * t);
        let s = sin(ph);
        let c = cos(ph);
        x = c;
        y = s;
        dx = -w * s;
        dy = w * c;
    }
    var z = 1.0;
    var dz = 0.0;
    if (inst.code == SCENARIO_HELIX) {
        z = HELIX_CLIMB_RATE * t;
        dz = HELIX_CLIMB_RATE;
    }
    return Reference(vec4<f32>(x, y, z, 1.0), vec4<f32>(dx, dy, dz, 0.0));
}
