//! The shader's numerical guards, run on the device on inputs that break unguarded code.
//! lavapipe is forgiving (it returns 4.0 for pow(-2, 2)); real GPUs return NaN, so each
//! probe below checks the guarded result itself, not merely that it is finite. The probe
//! kernel is the evaluation shader (`EVALUATE_WGSL`) plus one extra entry point that calls its functions on
//! inputs read from a buffer (so nothing is constant-folded).

use crate::probe::{probe_pipeline, read_back};
use crate::support::test_context;

const PROBE: &str = r#"
@group(0) @binding(5) var<storage, read_write> probe: array<f32>;

@compute @workgroup_size(1)
fn guards() {
    let n = 16u;
    // Inputs in probe[0..n], results in probe[n..].
    probe[n + 0u] = signed_power(probe[0], probe[1]);        // (-2)^2 signed: -4
    probe[n + 1u] = signed_power(probe[2], probe[3]);        // (-8)^(1/3) signed: -2
    probe[n + 2u] = signed_power(probe[4], probe[3]);        // 0^(1/3): 0
    probe[n + 3u] = signed_power(probe[0], probe[5]);        // (-2)^1 exact: -2
    probe[n + 4u] = nonlinear_gain(1.0, 1.0, probe[6], probe[7]); // exp(huge) clamped: 1
    probe[n + 5u] = wrap_angle(probe[8]);                    // 1000 rad wrapped
    probe[n + 6u] = sin(wrap_angle(probe[8]));
    probe[n + 7u] = select(0.0, 1.0, finite1(probe[9]));     // inf: 0
    probe[n + 8u] = select(0.0, 1.0, finite1(probe[10]));    // NaN: 0
    probe[n + 9u] = select(0.0, 1.0, finite1(probe[11]));    // 3e38: 1
    probe[n + 10u] = nlpid_term(1.0, 0.0, 0.0, probe[12], probe[0]); // |-2|^0.5 signed
    probe[n + 11u] = signed_power(probe[13], probe[12]);      // -tiny^0.5, sign kept
}
"#;

#[test]
fn guards_hold_on_the_device() {
    let Some(ctx) = test_context("guards_hold_on_the_device") else {
        return;
    };
    let device = &ctx.device;
    let pipeline = probe_pipeline(device, "guards", PROBE, "guards");
    let mut input = [0f32; 32];
    input[0] = -2.0;
    input[1] = 2.0;
    input[2] = -8.0;
    input[3] = 1.0 / 3.0;
    input[4] = 0.0;
    input[5] = 1.0;
    input[6] = 1e30;
    input[7] = 1e10;
    input[8] = 1000.0;
    input[9] = f32::INFINITY;
    input[10] = f32::NAN;
    input[11] = 3e38;
    input[12] = 0.5;
    input[13] = -1e-30;
    let bytes: &[u8] = bytemuck::cast_slice(&input);
    let buf = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("probe"),
        size: bytes.len() as u64,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&buf, 0, bytes);
    let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[wgpu::BindGroupEntry {
            binding: 5,
            resource: buf.as_entire_binding(),
        }],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }
    let out: Vec<f32> = read_back(&ctx, enc, &buf, bytes.len() as u64);
    let r = &out[16..];
    let close = |a: f32, b: f64, tol: f64| ((a as f64) - b).abs() <= tol * b.abs().max(1.0);
    eprintln!("probe results: {:?}", &r[..12]);
    assert!(close(r[0], -4.0, 1e-5), "signed_power(-2, 2) = {}", r[0]);
    assert!(close(r[1], -2.0, 1e-5), "signed_power(-8, 1/3) = {}", r[1]);
    assert_eq!(r[2], 0.0, "signed_power(0, 1/3)");
    assert_eq!(r[3], -2.0, "signed_power(-2, 1) must be exact");
    assert!(
        close(r[4], 1.0, 1e-6),
        "nonlinear_gain with mu beta^2 = 1e50: {}",
        r[4]
    );
    let w = 1000f64
        - std::f64::consts::TAU
            * ((1000f64 + std::f64::consts::PI) / std::f64::consts::TAU).floor();
    assert!(
        close(r[5], w, 1e-4),
        "wrap_angle(1000) = {} (f64 {w})",
        r[5]
    );
    assert!((r[5] as f64) >= -std::f64::consts::PI && (r[5] as f64) < std::f64::consts::PI + 1e-6);
    assert!(
        ((r[6] as f64) - 1000f64.sin()).abs() < 1e-3,
        "sin(wrap(1000)) = {}",
        r[6]
    );
    assert_eq!(r[7], 0.0, "finite1(inf)");
    assert_eq!(r[8], 0.0, "finite1(NaN)");
    assert_eq!(r[9], 1.0, "finite1(3e38)");
    assert!(
        close(r[10], -(2f64.sqrt()), 1e-5),
        "nlpid_term(-2, alpha 0.5) = {}",
        r[10]
    );
    assert!(
        r[11] <= 0.0 && r[11].is_finite(),
        "signed_power(-1e-30, 0.5) = {}",
        r[11]
    );
}
