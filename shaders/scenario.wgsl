// scenario.wgsl: twin of src/model/scenario.rs, the reference signals.

// The circle's and the helix's angular rate (0.1 pi rad/s) and start time (s).
const CIRCLE_RATE: f32 = 0.314159265358979323846;
const CIRCLE_START: f32 = 5.0;

struct Reference {
    value: vec4<f32>, // x, y, altitude, psi
    rate: vec4<f32>,
}

fn step_at(t: f32, t0: f32) -> f32 {
    return select(0.0, 1.0, t >= t0);
}

fn reference(t: f32) -> Reference {
    if (inst.code == 0u) {
        return Reference(inst.step_size, vec4<f32>(0.0));
    }
    if (SQUARE && inst.code == 3u) {
        return Reference(
            vec4<f32>(step_at(t, 10.0) - step_at(t, 50.0), step_at(t, 30.0) - step_at(t, 70.0), 1.0, 1.0),
            vec4<f32>(0.0),
        );
    }
    if (!CURVED) {
        return Reference(inst.step_size, vec4<f32>(0.0)); // not reached: no curve in the set
    }
    // Circle (1) and helix (2).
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
    if (inst.code == 2u) {
        z = 0.2 * t;
        dz = 0.2;
    }
    return Reference(vec4<f32>(x, y, z, 1.0), vec4<f32>(dx, dy, dz, 0.0));
}
