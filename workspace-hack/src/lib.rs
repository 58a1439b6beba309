//! No code: the crate only enables features of shared dependencies (see its Cargo.toml).
#![no_std]
