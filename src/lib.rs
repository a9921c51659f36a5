//! raytree: Whitted-style recursive ray tracing of real glTF 2.0 and OBJ scenes on the system's
//! Embree, writing scene-linear OpenEXR.
//!
//! Data flows one way, one module per stage:
//! [`scene`] (files → `Scene`) → [`accel`] (Embree BVH and ray queries) → [`render`] (camera,
//! tiles, shading) → [`film`] (pixel buffers → EXR and PNG files).

pub mod accel;
pub mod bench;
pub mod cli;
pub mod film;
pub mod render;
pub mod scene;
pub mod study;
