//! The `quadtune-gpu` binary: a thin layer over the `quadtune` library.

mod cli;

fn main() -> std::process::ExitCode {
    // Before any thread or wgpu instance exists: keeps Mesa's headless-probe complaints
    // ("XDG_RUNTIME_DIR is invalid ...") out of every command that looks for adapters.
    quadtune::gpu::context::quiet_device_select_layer();
    match cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
