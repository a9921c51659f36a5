//! Intel Embree, the system's shared library, through hand-written FFI.
//!
//! This folder is the only place in the crate with `unsafe` code: [`sys`] declares the C API
//! (both Embree 3 and 4; the version differences live in `sys::api`), [`device`] owns the
//! device and turns Embree's errors into Rust errors, [`scene`] builds Embree scenes from a
//! [`Scene`](crate::scene::Scene) and answers the queries of
//! [`Accelerator`](super::Accelerator), [`fpu`] sets flush-to-zero on tracing threads, and
//! [`config`] checks the device configuration string (`isa=`, `threads=`, ...) and names the
//! kernel family Embree runs under it.

pub mod config;
pub mod device;
pub mod fpu;
pub mod scene;
pub mod sys;

pub use config::{EmbreeConfig, Isa};
pub use device::{Device, EmbreeError};
pub use fpu::enable_flush_to_zero;
pub use scene::EmbreeScene;
