//! The host twins of the shader's structs (src/gpu/layout.rs) against the shader itself,
//! reflected with naga: same struct sizes, same member names, order and offsets; and the
//! shader's files against the Rust modules they twin. Needs no adapter.

use quadtune::gpu::kernel::{EVALUATE_WGSL, EVALUATE_WGSL_FILES};
use quadtune::gpu::layout::host_layout;
use std::collections::BTreeSet;
use std::path::Path;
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

/// The kernel is every file of shaders/ joined in the listed order; each file opens with
/// `// NAME: ...` naming the Rust module it twins, and every Rust file the shader's comments
/// name exists.
#[test]
fn shader_files_name_their_rust_twins() {
    let joined: String = EVALUATE_WGSL_FILES.iter().map(|(_, text)| *text).collect();
    assert_eq!(
        joined, EVALUATE_WGSL,
        "EVALUATE_WGSL is the files joined in order"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let on_disk: BTreeSet<String> = std::fs::read_dir(root.join("shaders"))
        .expect("shaders/ lists")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    let listed: BTreeSet<String> = EVALUATE_WGSL_FILES
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    assert_eq!(listed, on_disk, "every shaders/*.wgsl is joined, once");
    assert_eq!(
        listed.len(),
        EVALUATE_WGSL_FILES.len(),
        "a file listed twice"
    );
    let rust_paths = |text: &str| -> Vec<String> {
        text.split(|c: char| c.is_whitespace() || "(),;`".contains(c))
            .map(|w| w.trim_end_matches("'s").trim_end_matches(['.', ':']))
            .filter(|w| w.ends_with(".rs"))
            .map(str::to_string)
            .collect()
    };
    for (name, text) in EVALUATE_WGSL_FILES {
        let header: String = text
            .lines()
            .take_while(|l| l.starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        assert!(
            header.starts_with(&format!("// {name}: ")),
            "{name} does not open with `// {name}: `"
        );
        let twins = rust_paths(&header);
        assert!(
            !twins.is_empty(),
            "{name}'s opening comment names no Rust module"
        );
        for p in rust_paths(text) {
            assert!(
                p.starts_with("src/") || p.starts_with("tests/"),
                "{name} names {p:?}: give the path from the crate root"
            );
            assert!(
                root.join(&p).is_file(),
                "{name} names {p}, which does not exist"
            );
        }
    }
}
