//! The host twins of the shader's structs (src/gpu/layout.rs) against the shader itself,
//! reflected with naga: same struct sizes, same member names, order and offsets.
//! Needs no adapter.

use quadtune::gpu::kernel::EVALUATE_WGSL;
use quadtune::gpu::layout::host_layout;
use wgpu::naga;

#[test]
fn layout_matches_shader() {
    let module = naga::front::wgsl::parse_str(EVALUATE_WGSL).expect("shader parses");
    let mut layouter = naga::proc::Layouter::default();
    layouter
        .update(module.to_ctx())
        .expect("shader layout computes");
    for (name, size, members) in host_layout() {
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("struct {name} not in the shader"));
        let naga::TypeInner::Struct {
            members: shader_members,
            span,
        } = &ty.inner
        else {
            panic!("{name} is not a struct in the shader");
        };
        assert_eq!(*span as usize, size, "size of {name}");
        assert_eq!(
            layouter[handle].size as usize, size,
            "layout size of {name}"
        );
        assert_eq!(
            shader_members.len(),
            members.len(),
            "member count of {name}"
        );
        for (sm, (mname, off)) in shader_members.iter().zip(&members) {
            assert_eq!(sm.name.as_deref(), Some(*mname), "member order of {name}");
            assert_eq!(sm.offset as usize, *off, "offset of {name}.{mname}");
        }
    }
}

/// The shader validates (naga's full validation, as wgpu does at pipeline creation).
#[test]
fn shader_validates() {
    let module = naga::front::wgsl::parse_str(EVALUATE_WGSL).expect("shader parses");
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .expect("shader validates");
}

/// The sample loop must be the shader's only loop: the dispatch split's arithmetic
/// (loop_iterations_per_dispatch) counts one loop iteration per sample.
#[test]
fn shader_has_exactly_one_loop() {
    let module = naga::front::wgsl::parse_str(EVALUATE_WGSL).expect("shader parses");
    fn count(block: &naga::Block) -> usize {
        block
            .iter()
            .map(|s| match s {
                naga::Statement::Loop {
                    body, continuing, ..
                } => 1 + count(body) + count(continuing),
                naga::Statement::Block(b) => count(b),
                naga::Statement::If { accept, reject, .. } => count(accept) + count(reject),
                naga::Statement::Switch { cases, .. } => cases.iter().map(|c| count(&c.body)).sum(),
                _ => 0,
            })
            .sum()
    }
    let in_functions: usize = module.functions.iter().map(|(_, f)| count(&f.body)).sum();
    let in_entries: usize = module
        .entry_points
        .iter()
        .map(|e| count(&e.function.body))
        .sum();
    assert_eq!(in_functions, 0, "helper functions must not loop");
    assert_eq!(in_entries, 1, "the entry point has exactly the sample loop");
}
