//! Every constant the shader shares with the Rust code, read from the joined WGSL with naga
//! and compared with the Rust value it twins: the clamps, the scenario signals, the Philox
//! constants, the flag bits and the codes of the instance table and the uniform, the
//! overrides' defaults and the workgroup size. Every WGSL `const` must be listed here (a new
//! one is either shared and compared, or the test fails). Needs no adapter.

use quadtune::gpu::kernel::{Variant, EVALUATE_WGSL};
use quadtune::gpu::layout as gl;
use quadtune::instances::disturbance::TURBULENCE_BLOCK;
use quadtune::model::controller::{EXP_ARG_MAX, GENOME_LEN};
use quadtune::model::scenario as sc;
use quadtune::model::scenario::Scenario;
use quadtune::num::philox;
use std::collections::BTreeSet;
use wgpu::naga;

/// A constant's value, as WGSL holds it.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    U32(u32),
    /// Compared bit for bit.
    F32(f32),
    Bool(bool),
    Vector(Vec<Value>),
}

fn u(v: u32) -> Value {
    Value::U32(v)
}

/// The Rust value in the shader's f32 (the f64 constants round once, as the host's casts do).
fn f(v: f64) -> Value {
    Value::F32(v as f32)
}

fn code(s: Scenario) -> Value {
    u(s.code())
}

/// (WGSL name, Rust value) of every shared `const`.
fn shared_constants() -> Vec<(&'static str, Value)> {
    vec![
        // src/num/mod.rs wrap_angle.
        ("PI", f(std::f64::consts::PI)),
        ("TWO_PI", f(std::f64::consts::TAU)),
        // src/model/controller.rs.
        ("EXP_ARG_MAX", f(EXP_ARG_MAX)),
        ("GENOME_LEN", u(GENOME_LEN as u32)),
        // src/model/scenario.rs.
        ("CIRCLE_RATE", f(sc::CIRCLE_RATE)),
        ("CIRCLE_START", f(sc::CIRCLE_START)),
        ("HELIX_CLIMB_RATE", f(sc::HELIX_CLIMB_RATE)),
        ("SQUARE_X_ON", f(sc::SQUARE_X_ON)),
        ("SQUARE_X_OFF", f(sc::SQUARE_X_OFF)),
        ("SQUARE_Y_ON", f(sc::SQUARE_Y_ON)),
        ("SQUARE_Y_OFF", f(sc::SQUARE_Y_OFF)),
        ("SCENARIO_STEP", code(Scenario::Step)),
        ("SCENARIO_CIRCLE", code(Scenario::Circle)),
        ("SCENARIO_HELIX", code(Scenario::Helix)),
        ("SCENARIO_SQUARE", code(Scenario::Square)),
        // src/num/philox.rs.
        ("PHILOX_M0", u(philox::M0)),
        ("PHILOX_M1", u(philox::M1)),
        (
            "PHILOX_W",
            Value::Vector(vec![u(philox::W0), u(philox::W1)]),
        ),
        // src/instances/disturbance.rs.
        ("TURBULENCE_BLOCK", u(TURBULENCE_BLOCK)),
        // src/sim/response.rs.
        ("RESPONSE_UNSET", f(quadtune::sim::response::UNSET)),
        // src/sim/envelope.rs.
        (
            "ENVELOPE_WINDOWS",
            u(quadtune::sim::ENVELOPE_WINDOWS as u32),
        ),
        // src/gpu/layout.rs.
        ("OUT_MAGIC", u(gl::OUT_MAGIC)),
        ("ENVELOPE_UNSET", Value::F32(gl::ENVELOPE_UNSET)),
        ("F_GUST", u(gl::F_GUST)),
        ("F_TURBULENCE", u(gl::F_TURBULENCE)),
        ("F_NOISE", u(gl::F_NOISE)),
        ("F_ROTORS", u(gl::F_ROTORS)),
        ("F_MOTOR_LAG", u(gl::F_MOTOR_LAG)),
        ("FEEDFORWARD_OFF", u(gl::FEEDFORWARD_OFF)),
        ("FEEDFORWARD_ON", u(gl::FEEDFORWARD_ON)),
        ("MIXING_EXACT_INVERSE", u(gl::MIXING_EXACT_INVERSE)),
        ("MIXING_PAPER_EQ15", u(gl::MIXING_PAPER_EQ15)),
        ("OUTER_THRUST_LIVE", u(gl::OUTER_THRUST_LIVE)),
        ("OUTER_THRUST_HOVER", u(gl::OUTER_THRUST_HOVER)),
        ("DERIVATIVE_MEASURED_RATE", u(gl::DERIVATIVE_MEASURED_RATE)),
        (
            "DERIVATIVE_ERROR_DIFFERENCE",
            u(gl::DERIVATIVE_ERROR_DIFFERENCE),
        ),
        ("RATES_KINEMATIC", u(gl::RATES_KINEMATIC)),
        ("RATES_BODY_STATES", u(gl::RATES_BODY_STATES)),
    ]
}

/// The value of a global expression (literals and compositions of them: what naga leaves
/// of a `const` initialiser after constant evaluation).
fn value(module: &naga::Module, h: naga::Handle<naga::Expression>) -> Value {
    match &module.global_expressions[h] {
        naga::Expression::Literal(naga::Literal::U32(v)) => Value::U32(*v),
        naga::Expression::Literal(naga::Literal::F32(v)) => Value::F32(*v),
        naga::Expression::Literal(naga::Literal::Bool(v)) => Value::Bool(*v),
        naga::Expression::Compose { components, .. } => {
            Value::Vector(components.iter().map(|&c| value(module, c)).collect())
        }
        naga::Expression::Constant(c) => value(module, module.constants[*c].init),
        other => panic!("unexpected constant expression {other:?}"),
    }
}

/// Compares one table with the shader's constants; returns the mismatches.
fn mismatches(module: &naga::Module, table: &[(&str, Value)]) -> Vec<String> {
    let mut bad = Vec::new();
    let wgsl: Vec<(String, Value)> = module
        .constants
        .iter()
        .filter_map(|(_, c)| Some((c.name.clone()?, value(module, c.init))))
        .collect();
    for (name, rust) in table {
        match wgsl.iter().find(|(n, _)| n == name) {
            None => bad.push(format!("{name}: not a constant of the shader")),
            Some((_, w)) if w != rust => bad.push(format!("{name}: WGSL {w:?}, Rust {rust:?}")),
            Some(_) => {}
        }
    }
    let listed: BTreeSet<&str> = table.iter().map(|(n, _)| *n).collect();
    for (name, _) in &wgsl {
        if !listed.contains(name.as_str()) {
            bad.push(format!(
                "{name}: a shader constant with no Rust twin in gpu_constants.rs"
            ));
        }
    }
    bad
}

fn module_of(source: &str) -> naga::Module {
    naga::front::wgsl::parse_str(source).expect("shader parses")
}

#[test]
fn shared_constants_match_rust() {
    let bad = mismatches(&module_of(EVALUATE_WGSL), &shared_constants());
    assert!(
        bad.is_empty(),
        "shader constants differ:\n{}",
        bad.join("\n")
    );
}

/// The check fails on a constant changed, removed or added in the WGSL alone.
#[test]
fn a_constant_changed_in_the_shader_alone_is_caught() {
    let table = shared_constants();
    let changed = EVALUATE_WGSL.replace(
        "const TURBULENCE_BLOCK: u32 = 3u;",
        "const TURBULENCE_BLOCK: u32 = 4u;",
    );
    assert_ne!(changed, EVALUATE_WGSL, "the declaration to change is gone");
    let bad = mismatches(&module_of(&changed), &table);
    assert!(
        bad.len() == 1 && bad[0].starts_with("TURBULENCE_BLOCK: WGSL U32(4)"),
        "{bad:?}"
    );
    // (A constant the code uses cannot go without the parse failing; this one is unused.)
    let removed = EVALUATE_WGSL.replace("const SCENARIO_CIRCLE: u32 = 1u;", "");
    assert_ne!(removed, EVALUATE_WGSL, "the declaration to remove is gone");
    let bad = mismatches(&module_of(&removed), &table);
    assert_eq!(bad, ["SCENARIO_CIRCLE: not a constant of the shader"]);
    let added = format!("{EVALUATE_WGSL}\nconst F_SPARE: u32 = 32u;\n");
    let bad = mismatches(&module_of(&added), &table);
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(bad[0].starts_with("F_SPARE: a shader constant with no Rust twin"));
}

/// The `override` constants are the names `Variant` sets, and their defaults are the nominal
/// zoh variant's.
#[test]
fn overrides_are_the_variant_constants() {
    let module = module_of(EVALUATE_WGSL);
    let wgsl: Vec<(String, Value)> = module
        .overrides
        .iter()
        .map(|(_, o)| {
            let name = o.name.clone().expect("named override");
            let init = o.init.unwrap_or_else(|| panic!("{name} has no default"));
            (name, value(&module, init))
        })
        .collect();
    let rust: Vec<(String, Value)> = Variant::default()
        .constants()
        .iter()
        .map(|(n, v)| (n.to_string(), Value::Bool(*v != 0.0)))
        .collect();
    let sorted = |mut v: Vec<(String, Value)>| {
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    assert_eq!(sorted(wgsl), sorted(rust));
}

/// The entry point's workgroup size is the host's, and the private genome copy holds
/// GENOME_LEN genes.
#[test]
fn workgroup_and_genome_sizes_match_rust() {
    let module = module_of(EVALUATE_WGSL);
    let main = module
        .entry_points
        .iter()
        .find(|e| e.name == "main")
        .expect("entry point main");
    assert_eq!(main.workgroup_size, [gl::WORKGROUP_SIZE, 1, 1]);
    let (_, gk) = module
        .global_variables
        .iter()
        .find(|(_, g)| g.name.as_deref() == Some("gk"))
        .expect("the private genome copy gk");
    let naga::TypeInner::Array {
        base,
        size: naga::ArraySize::Constant(n),
        ..
    } = module.types[gk.ty].inner
    else {
        panic!("gk is not a fixed-size array");
    };
    let naga::TypeInner::Vector { size, .. } = module.types[base].inner else {
        panic!("gk holds no vectors");
    };
    assert_eq!(n.get() * size as u32, GENOME_LEN as u32);
    assert_eq!(gl::GENOME_FLOATS, GENOME_LEN);
}
