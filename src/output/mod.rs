//! Run outputs: CSV time series, VTK frames (+ .pvd series), the JSON summary, PNG pictures.
//! Everything is flushed as it is written, so an interrupted run leaves valid files.

pub mod csv;
#[cfg(feature = "cli")]
pub mod picture;
pub mod summary;
pub mod vtk;
