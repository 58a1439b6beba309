// envelope.wgsl: twin of src/sim/envelope.rs EnvelopeAcc (new, add) and EnvelopeWindows
// (window): the error envelope of one run, in `env` during a dispatch and in `envelopes`
// between dispatches (src/gpu/layout.rs EnvelopeState).

var<private> env: EnvelopeState;

// EnvelopeAcc::new: no window reached yet.
// Written out, not looped: the sample loop stays the kernel's only loop.
fn envelope_start() -> EnvelopeState {
    let h = vec4<f32>(-ENVELOPE_UNSET);
    let l = vec4<f32>(ENVELOPE_UNSET);
    let high = array<vec4<f32>, ENVELOPE_WINDOWS>(h, h, h, h);
    let low = array<vec4<f32>, ENVELOPE_WINDOWS>(l, l, l, l);
    return EnvelopeState(high, high, low, low);
}

// EnvelopeAcc::add: sample k's true errors into its window (none before the tail).
fn envelope_add(k: u32, e_a: vec3<f32>, e_b: vec3<f32>) {
    if (k < inst.env_from) {
        return;
    }
    let w = min((k - inst.env_from) / inst.env_len, ENVELOPE_WINDOWS - 1u);
    let a = vec4<f32>(e_a, 0.0);
    let b = vec4<f32>(e_b, 0.0);
    env.high_a[w] = max(env.high_a[w], a);
    env.high_b[w] = max(env.high_b[w], b);
    env.low_a[w] = min(env.low_a[w], a);
    env.low_b[w] = min(env.low_b[w], b);
}
