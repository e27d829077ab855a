//! Output for firn: everything the simulator writes to disk.
//!
//! * [`write_atomic`] / [`write_atomic_with`]: crash-safe file writes (temporary sibling,
//!   `fsync`, rename), so a killed run never leaves a truncated frame under its final name.
//! * [`encode_ply`] / [`write_ply`] / [`read_ply`]: binary little-endian PLY point clouds of
//!   particles (positions, velocities, body id and any named scalar columns) that Houdini,
//!   Blender and ParaView import directly.
//! * [`write_vdb`] / [`encode_vdb`]: OpenVDB `.vdb` files (format 224, 5-4-3 trees of float
//!   and vec3s grids, zlib or no compression) that Houdini, Blender and OpenVDB's tools read.
//! * [`rasterise`]: particles to `density` (kg/m^3), `v` (m/s), a `surface` level set and
//!   mass-weighted extras, as grids for [`write_vdb`]; [`volume_part`] builds the same grids
//!   in parts (each from the particles near its own leaves) for distributed runs.
//! * [`write_vtu`] / [`write_pvd`]: VTK XML unstructured grids of particles (binary point
//!   data, tensors included) and the `.pvd` collection that makes them a time series in
//!   ParaView.
//! * [`render_preview`] / [`write_png`] / [`contact_sheet`] / [`write_animation`]: a shaded,
//!   z-buffered PNG render of the particles that a person can glance at while a simulation
//!   runs, coloured by body or by a field ([`ColourScale`]) and stamped with its frame and time
//!   ([`FrameStamp`]); contact sheets and APNG animations of many previews. [`PreviewRender`]
//!   renders a scene in parts (one per rank) whose canvases join exactly
//!   ([`PreviewCanvas::composite`]).
//!
//! The crate deliberately depends on no other firn crate: it takes plain slices
//! (`&[[f32; 3]]`, `&[u32]`, ...) so every simulator crate can call it.

pub mod atomic;
pub mod error;
pub mod ply;
pub mod preview;
pub mod vdb;
pub mod volume;
pub mod volume_part;
pub mod vtk;

#[cfg(test)]
mod test_util;

pub use atomic::{remove_stale_temps, write_atomic, write_atomic_with};
pub use error::{IoError, Result};
pub use ply::{PlyData, PlyParticles, ScalarColumn, decode_ply, encode_ply, read_ply, write_ply};
pub use preview::{
    COLLIDER_COLOUR, ColourScale, FrameStamp, PngText, PointSum, PreviewCanvas, PreviewRender,
    PreviewScene, PreviewSettings, Rgb8Image, categorical, contact_sheet, encode_animation,
    encode_png, read_png, read_png_with_text, render_preview, viridis, write_animation, write_png,
    write_png_with_text,
};
pub use vdb::{
    AnyGrid, GridClass, LeafBlock, LeafMask, Tile, TileSpan, VdbCompression, VdbGrid, VdbTransform,
    VdbValue, VectorType, encode_vdb, write_vdb,
};
pub use volume::{ParticleVolume, VELOCITY_GRID, VolumeSettings, Volumes, rasterise};
pub use vtk::{
    PvdEntry, VtkArray, VtkPoints, VtkValues, encode_pvd, encode_vtu, write_pvd, write_vtu,
};
