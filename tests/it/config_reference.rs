//! The configuration reference (`quadtune-gpu config-reference`, docs/configuration.md): it
//! lists every key the schema writes, its allowed ranges are the ones `validate` enforces, and
//! the file in the repository is the command's output.

use quadtune::config::reference::{
    lookup, section_base, Allowed, DefaultValue, Edge, Interval, Key, Section, PLACEHOLDERS,
    SECTIONS,
};
use quadtune::config::Config;
use std::collections::BTreeSet;
use std::process::Command;

/// Every concrete path a reference key stands for (each placeholder replaced by each name).
fn concrete_paths(section: &Section, key: &Key) -> Vec<String> {
    let path = section.path(key);
    for (p, names) in PLACEHOLDERS {
        if path.contains(p) {
            return names.iter().map(|n| path.replace(p, n)).collect();
        }
    }
    vec![path]
}

/// The leaf keys of a TOML value: tables recurse (an empty one is a leaf), arrays of tables
/// recurse into their first element as `name[]`, other values are leaves.
fn leaves(prefix: &str, v: &toml::Value, out: &mut BTreeSet<String>) {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        toml::Value::Table(t) if !t.is_empty() => {
            for (k, v) in t {
                leaves(&join(k), v, out);
            }
        }
        toml::Value::Array(a) if a.first().is_some_and(|e| e.is_table()) => {
            leaves(&format!("{prefix}[]"), &a[0], out);
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

fn reference_paths() -> BTreeSet<String> {
    SECTIONS
        .iter()
        .flat_map(|s| s.keys.iter().flat_map(|k| concrete_paths(s, k)))
        .collect()
}

#[test]
fn every_key_the_default_config_writes_is_in_the_reference() {
    let known = reference_paths();
    let text = Config::default().to_toml();
    let root: toml::Value = toml::from_str(&text).unwrap();
    let mut emitted = BTreeSet::new();
    leaves("", &root, &mut emitted);
    assert!(emitted.len() > 100, "{emitted:?}");
    let missing: Vec<_> = emitted.difference(&known).collect();
    assert!(
        missing.is_empty(),
        "keys of Config::default().to_toml() missing from the reference \
         (src/config/reference.rs): {missing:?}"
    );
}

#[test]
fn every_key_of_the_optional_sections_is_in_the_reference() {
    // Tables absent by default (the scenario sets, LPID gains) as their setup writes them.
    let known = reference_paths();
    for section in SECTIONS.iter().filter(|s| !s.setup.is_empty()) {
        let base = section_base(section).unwrap();
        let mut emitted = BTreeSet::new();
        leaves("", &base, &mut emitted);
        let prefix = format!("{}.", section.name);
        let missing: Vec<_> = emitted
            .iter()
            .filter(|k| k.starts_with(&prefix))
            .filter(|k| !known.contains(*k))
            .collect();
        assert!(missing.is_empty(), "{}: {missing:?}", section.name);
    }
}

#[test]
fn every_default_the_reference_reads_exists() {
    for section in SECTIONS {
        let base = section_base(section).unwrap();
        for key in section.keys {
            for path in concrete_paths(section, key) {
                let found = lookup(&base, &path);
                match key.default {
                    DefaultValue::Schema => assert!(found.is_some(), "{path}: no default"),
                    DefaultValue::Absent(_) => assert!(found.is_none(), "{path} is present"),
                    DefaultValue::Required => {
                        assert!(found.is_some(), "{path}: the section's setup lacks it")
                    }
                }
            }
        }
    }
}

/// A TOML value written inline (what `--set` parses).
fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => format!(
            "{{{}}}",
            t.iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        toml::Value::Array(a) => {
            format!("[{}]", a.iter().map(inline).collect::<Vec<_>>().join(", "))
        }
        toml::Value::Float(x) => float(*x),
        other => other.to_string(),
    }
}

fn float(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{x:?}")
    }
}

fn parse(value: &str) -> toml::Value {
    let mut t: toml::Table = toml::from_str(&format!("v = {value}")).unwrap();
    t.remove("v").unwrap()
}

/// The overrides that set `path` (a concrete key of `section`) to `value` on top of the
/// section's setup, and the name an error about it carries. Keys of an array of tables are
/// set inside the setup's first element.
fn overrides(section: &Section, path: &str, value: &str) -> (Vec<String>, String) {
    match path.split_once("[].") {
        None => {
            let mut ov: Vec<String> = section.setup.iter().map(|s| s.to_string()).collect();
            ov.push(format!("{path}={value}"));
            (ov, path.to_string())
        }
        Some((array, field)) => {
            let prefix = format!("{array}=");
            let mut ov = Vec::new();
            let mut element = None;
            for s in section.setup {
                match s.strip_prefix(&prefix) {
                    Some(v) => element = Some(parse(v)),
                    None => ov.push(s.to_string()),
                }
            }
            let mut list = element.expect("the setup gives the array");
            let mut cur = &mut list.as_array_mut().unwrap()[0];
            let parts: Vec<&str> = field.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                cur = cur.get_mut(*part).unwrap();
            }
            cur.as_table_mut()
                .unwrap()
                .insert(parts[parts.len() - 1].to_string(), parse(value));
            ov.push(format!("{array}={}", inline(&list)));
            (ov, path.replace("[]", "[0]"))
        }
    }
}

/// Whether a configuration error is about `key`: its message starts with the key (as the
/// range checks write it, for a sampled set's instance 0 as "scenarios.sample (instance 0)"),
/// or names it as the key a value failed to parse at (which leaves out array indices).
fn names(message: &str, key: &str) -> bool {
    let body = message.strip_prefix("invalid config: ").unwrap_or(message);
    let sampled = key.replacen("scenarios.sample.", "scenarios.sample (instance 0).", 1);
    let at_start = [key, sampled.as_str()].iter().any(|k| {
        body.strip_prefix(k)
            .is_some_and(|rest| rest.starts_with([' ', '[', '.', ':']))
    });
    at_start || message.contains(&format!("in `{}`", key.replace("[0]", "")))
}

fn value_of(x: f64, len: usize) -> String {
    if len == 0 {
        float(x)
    } else {
        format!("[{}]", vec![float(x); len].join(", "))
    }
}

fn beyond(edge: Edge, below: bool) -> Option<f64> {
    let step = |x: f64| 1e-6 * x.abs().max(1.0);
    match edge {
        Edge::Closed(x) if below => Some(x - step(x)),
        Edge::Closed(x) => Some(x + step(x)),
        Edge::Open(x) => Some(x),
        Edge::Unbounded => None,
    }
}

/// Numbers outside an interval (non-finite ones included) and the closed edges inside it.
fn number_probes(range: &Interval) -> (Vec<f64>, Vec<f64>) {
    let mut outside = vec![f64::NAN];
    outside.extend(beyond(range.lo, true));
    outside.extend(beyond(range.hi, false));
    if range.hi == Edge::Unbounded {
        outside.push(f64::INFINITY);
    }
    let edges = [range.lo, range.hi]
        .into_iter()
        .filter_map(|e| match e {
            Edge::Closed(x) => Some(x),
            _ => None,
        })
        .collect();
    (outside, edges)
}

/// Values (TOML) a key must reject, and values it must not reject as its own fault.
fn probes(allowed: &Allowed) -> (Vec<String>, Vec<String>) {
    let quoted = |n: &str| format!("\"{n}\"");
    match allowed {
        Allowed::Number { range, len } => {
            let (outside, edges) = number_probes(range);
            (
                outside.iter().map(|&x| value_of(x, *len)).collect(),
                edges.iter().map(|&x| value_of(x, *len)).collect(),
            )
        }
        Allowed::Span(range) => {
            let (outside, edges) = number_probes(range);
            let lo = match range.lo {
                Edge::Closed(x) => x,
                Edge::Open(x) => x + 1.0,
                Edge::Unbounded => 0.0,
            };
            let hi = match range.hi {
                Edge::Closed(x) | Edge::Open(x) if x < lo + 1.0 => (lo + x) / 2.0,
                _ => lo + 1.0,
            };
            let mut reject: Vec<String> = outside.iter().map(|&x| value_of(x, 2)).collect();
            reject.push(format!("[{}, {}]", float(hi), float(lo)));
            (reject, edges.iter().map(|&x| value_of(x, 2)).collect())
        }
        Allowed::Integer(range) => {
            let mut reject = Vec::new();
            let mut accept = Vec::new();
            if let Edge::Closed(x) = range.lo {
                reject.push(format!("{}", x as i64 - 1));
                accept.push(format!("{}", x as i64));
            }
            if let Edge::Closed(x) = range.hi {
                reject.push(format!("{}", x as i64 + 1));
                accept.push(format!("{}", x as i64));
            }
            (reject, accept)
        }
        Allowed::Bool => (vec!["3".into()], vec!["true".into(), "false".into()]),
        Allowed::OneOf(list) => (
            vec![quoted("no-such-name")],
            list().iter().map(|n| quoted(n)).collect(),
        ),
        Allowed::Names { of, distinct } => {
            let first = of()[0];
            let mut reject = vec!["[]".to_string(), format!("[{}]", quoted("no-such-name"))];
            if *distinct {
                reject.push(format!("[{}, {}]", quoted(first), quoted(first)));
            }
            (
                reject,
                of().iter().map(|n| format!("[{}]", quoted(n))).collect(),
            )
        }
        Allowed::Rule { breaking, .. } => {
            (breaking.iter().map(|s| s.to_string()).collect(), vec![])
        }
    }
}

#[test]
fn every_range_in_the_reference_is_the_one_validate_enforces() {
    let mut checked = 0;
    let mut failures: Vec<String> = Vec::new();
    for section in SECTIONS {
        for key in section.keys {
            let (reject, accept) = probes(&key.allowed);
            for path in concrete_paths(section, key) {
                for value in &reject {
                    let (ov, name) = overrides(section, &path, value);
                    match Config::default().with_overrides(&ov) {
                        Ok(_) => failures.push(format!(
                            "{path} = {value} is accepted; the reference says {}",
                            key.allowed
                        )),
                        Err(e) if !names(&e.to_string(), &name) => failures.push(format!(
                            "{path} = {value}: the error does not name {name}: {e}"
                        )),
                        Err(_) => {}
                    }
                    checked += 1;
                }
                for value in &accept {
                    let (ov, name) = overrides(section, &path, value);
                    match Config::default().with_overrides(&ov) {
                        Err(e) if names(&e.to_string(), &name) => failures.push(format!(
                            "{path} = {value} is rejected; the reference allows {}: {e}",
                            key.allowed
                        )),
                        _ => {}
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "the reference (src/config/reference.rs) and validate disagree:\n{}",
        failures.join("\n")
    );
    assert!(checked > 500, "{checked} probes");
}

#[test]
fn docs_configuration_md_is_the_commands_output() {
    let out = Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
        .arg("config-reference")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let generated = String::from_utf8(out.stdout).unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/configuration.md");
    let file = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        file == generated,
        "docs/configuration.md differs from `quadtune-gpu config-reference`; regenerate it with \
         `cargo run --release -- config-reference > docs/configuration.md`"
    );
    for section in SECTIONS {
        for key in section.keys {
            assert!(
                generated.contains(&format!("| `{}` |", key.name)),
                "{}",
                key.name
            );
        }
    }
}
