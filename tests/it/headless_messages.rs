//! On a headless machine (no XDG_RUNTIME_DIR) Mesa's device-select Vulkan layer prints
//! "XDG_RUNTIME_DIR is invalid or not set" on every adapter probe; the binary disables that
//! layer before anything probes (`quiet_device_select_layer`), so `info` and a default
//! tuning run print no such line, and the adapters found stay the same.

use std::path::PathBuf;
use std::process::{Command, Output};

const MESSAGE: &str = "XDG_RUNTIME_DIR";

/// The binary with the user's environment as a headless root shell has it: no runtime dir,
/// no device-select choice of its own.
fn headless(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
        .args(args)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .env_remove("MESA_VK_DEVICE_SELECT")
        .output()
        .expect("runs the binary")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn assert_quiet(what: &str, o: &Output) {
    let all = text(o);
    assert!(o.status.success(), "{what} failed: {all}");
    let bad: Vec<&str> = all.lines().filter(|l| l.contains(MESSAGE)).collect();
    assert!(
        bad.is_empty(),
        "{what} printed {bad:?}; full output:\n{all}"
    );
}

/// The adapter lines of `info` ("  name (backend, type, ...)" under "adapters (n):").
fn adapter_lines(info_output: &str) -> Vec<String> {
    info_output
        .lines()
        .skip_while(|l| !l.starts_with("adapters ("))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .map(str::to_string)
        .collect()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qt-headless-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn info_prints_no_runtime_dir_message() {
    assert_quiet("info", &headless(&["info"]));
}

#[test]
fn default_tuning_prints_no_runtime_dir_message() {
    // The default backend (auto) probes the adapters; one generation of 64 is enough.
    let out = tmp("tune");
    let o = headless(&[
        "--population",
        "64",
        "--generations",
        "1",
        "--time-budget",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let _ = std::fs::remove_dir_all(&out);
    assert_quiet("a default tuning run", &o);
}

/// Where Mesa's device-select layer is installed (Debian's mesa-vulkan-drivers).
fn device_select_installed() -> bool {
    [
        "/usr/share/vulkan/implicit_layer.d/VkLayer_MESA_device_select.json",
        "/etc/vulkan/implicit_layer.d/VkLayer_MESA_device_select.json",
    ]
    .iter()
    .any(|m| std::path::Path::new(m).exists())
}

#[test]
fn the_adapters_found_stay_the_same() {
    // Layer off (the binary's default): lavapipe (or the machine's GPU) is still found.
    let off = headless(&["info", "--backend", "gpu"]);
    let off_text = text(&off);
    let off_list = adapter_lines(&off_text);
    if off_list.is_empty() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set and `info --backend gpu` lists no adapter (lavapipe expected):\n{off_text}"
        );
        eprintln!("SKIPPED the_adapters_found_stay_the_same: no Vulkan adapter");
        return;
    }
    assert_quiet("info --backend gpu", &off);
    assert!(
        off_text.contains("backend (gpu): gpu (f32) on"),
        "no adapter chosen with the layer off:\n{off_text}"
    );
    if !device_select_installed() {
        eprintln!("SKIPPED the layer-on half: Mesa's device-select layer is not installed");
        return;
    }
    // A user's MESA_VK_DEVICE_SELECT keeps the layer: "list" makes it print the devices (and
    // exit), which it could not do if the binary had turned it off.
    let listed = headless_with(&["info"], "list");
    let listing = String::from_utf8_lossy(&listed.stderr).to_string();
    assert!(
        listing.contains("selectable devices:"),
        "MESA_VK_DEVICE_SELECT=list should reach the layer:\n{}",
        text(&listed)
    );
    // Layer on with the first listed device chosen: the same adapters as with it off.
    let id = listing
        .lines()
        .find_map(|l| l.trim().strip_prefix("GPU 0: "))
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no device id in the layer's list:\n{listing}"))
        .to_string();
    let on = headless_with(&["info", "--backend", "gpu"], &id);
    assert_quiet(
        &format!("info --backend gpu, MESA_VK_DEVICE_SELECT={id}"),
        &on,
    );
    assert_eq!(
        off_list,
        adapter_lines(&text(&on)),
        "layer on:\n{}",
        text(&on)
    );
}

/// [`headless`] with the user's own MESA_VK_DEVICE_SELECT.
fn headless_with(args: &[&str], device_select: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_quadtune-gpu"))
        .args(args)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .env("MESA_VK_DEVICE_SELECT", device_select)
        .output()
        .expect("runs the binary")
}
