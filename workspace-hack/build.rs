//! Empty: it exists so that the `[build-dependencies]` take part in the host features.
fn main() {}
