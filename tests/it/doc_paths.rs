//! Every repository path named in a comment or a document exists: a comment that points a
//! reader at `src/sim/cascade.rs` or `shaders/step.wgsl` must not point at a file that has
//! moved or gone.

use std::path::{Path, PathBuf};

/// The top-level folders whose paths are checked when text names them.
const ROOTS: [&str; 10] = [
    "src/",
    "docs/",
    "workspace-hack/",
    "shaders/",
    "tests/",
    "scripts/",
    "benches/",
    "examples/",
    "configs/",
    "python/",
];
/// Files whose text is read: source, shaders, docs, scripts, configurations.
const TEXT: [&str; 9] = ["rs", "wgsl", "md", "py", "pyi", "sh", "toml", "c", "txt"];
/// Folders that hold build output or local state, not the product.
const SKIP: [&str; 8] = [
    "target",
    ".git",
    ".venv",
    "runs",
    "out",
    "node_modules",
    "__pycache__",
    ".pytest_cache",
];

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            if !SKIP.contains(&name.as_str()) && !name.starts_with(".venv") {
                text_files(&path, out);
            }
        } else if path
            .extension()
            .is_some_and(|e| TEXT.contains(&e.to_string_lossy().as_ref()))
        {
            out.push(path);
        }
    }
}

fn path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/' | '{' | '}' | ',' | '*')
}

/// `a/{b,c}.rs` as `a/b.rs` and `a/c.rs` (one brace group, the form the docs use).
fn expand_braces(token: &str) -> Vec<String> {
    match (token.find('{'), token.find('}')) {
        (Some(open), Some(close)) if open < close => token[open + 1..close]
            .split(',')
            .map(|part| format!("{}{part}{}", &token[..open], &token[close + 1..]))
            .collect(),
        _ => vec![token.to_string()],
    }
}

/// The repository paths a text names: a token that starts with one of [`ROOTS`] at a word
/// boundary (so `python/src/lib.rs` is one path, not `src/lib.rs`), without trailing punctuation.
/// Globs and templates (`*`, `{}`, `{name}`, `...`) are not checked.
fn named_paths(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (start, _) in text.char_indices() {
        let before = text[..start].chars().next_back();
        if before.is_some_and(|c| path_char(c) || c == '$' || c == '~') {
            continue;
        }
        let rest = &text[start..];
        if !ROOTS.iter().any(|r| rest.starts_with(r)) {
            continue;
        }
        let end = rest.find(|c: char| !path_char(c)).unwrap_or(rest.len());
        let token = rest[..end].trim_end_matches(['.', ',', '/']);
        if token.contains('*') || token.contains("{}") || token.contains("..") {
            continue;
        }
        // An unclosed brace is prose, and a brace group without a comma is a format template
        // (`configs/paper-{kind}.toml`), not a list of paths.
        if token.contains('{') != token.contains('}')
            || (token.contains('{') && !token.contains(','))
        {
            continue;
        }
        found.extend(expand_braces(token));
    }
    found
}

#[test]
fn brace_groups_and_word_boundaries_are_read_as_a_reader_would() {
    let text = "see src/sim/{cascade,step}.rs, python/src/lib.rs and ~/.cargo/registry/src/ \
                or src/gpu/mod.rs. Not $src/x or shaders/*.wgsl.";
    assert_eq!(
        named_paths(text),
        [
            "src/sim/cascade.rs",
            "src/sim/step.rs",
            "python/src/lib.rs",
            "src/gpu/mod.rs"
        ]
    );
}

#[test]
fn every_path_named_in_a_comment_or_document_exists() {
    let root = repo();
    let mut files = Vec::new();
    text_files(&root, &mut files);
    files.push(root.join("README.md"));
    assert!(files.len() > 50, "only {} text files found", files.len());
    let mut missing = Vec::new();
    for file in &files {
        let Ok(text) = std::fs::read_to_string(file) else {
            continue;
        };
        for (line_no, line) in text.lines().enumerate() {
            for path in named_paths(line) {
                if !root.join(&path).exists() {
                    let shown = file.strip_prefix(&root).unwrap_or(file).display();
                    missing.push(format!("{shown}:{}: {path}", line_no + 1));
                }
            }
        }
    }
    assert!(
        missing.is_empty(),
        "paths named but not in the repository:\n{}",
        missing.join("\n")
    );
}
