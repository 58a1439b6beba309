//! The `quadtune-gpu` binary: a thin layer over the `quadtune` library.

mod cli;

fn main() -> std::process::ExitCode {
    // Before any thread or wgpu instance exists: keeps Mesa's headless-probe complaints
    // ("XDG_RUNTIME_DIR is invalid ...") out of every command that looks for adapters.
    quiet_device_select_layer();
    default_sigpipe();
    match cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

/// Disables Mesa's device-select Vulkan layer unless the user chose otherwise: on a headless
/// machine (no XDG_RUNTIME_DIR) it probes the windowing system while wgpu enumerates adapters
/// and prints "XDG_RUNTIME_DIR is invalid or not set" to stderr, which reads as a failure. The
/// layer only reorders devices (`GpuContext::new` ranks adapters itself), so nothing is lost;
/// it stays on when `NODEVICE_SELECT` or `MESA_VK_DEVICE_SELECT` is set. The Vulkan loader
/// reads the variable when an instance is created, so call this first thing in `main`, before
/// any thread exists (setting the environment while another thread reads it is a data race):
/// `main` does.
fn quiet_device_select_layer() {
    if std::env::var_os("NODEVICE_SELECT").is_none()
        && std::env::var_os("MESA_VK_DEVICE_SELECT").is_none()
    {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// A reader that closes the pipe early (`quadtune-gpu simulate --json | head -c 100`) ends
/// the process quietly, as it ends any Unix filter: Rust's runtime ignores SIGPIPE, and
/// `println!` then panics on the failed write.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: called first thing in `main`, before any thread exists; it only restores the
    // default disposition of one signal.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}
