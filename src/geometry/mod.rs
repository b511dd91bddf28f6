//! Space: periodic wrap, the cell-linked neighbour search, the initial particle layout and its
//! packing.

mod layout;
mod neighbours;
mod packing;
mod pairs;
mod periodic;

pub use layout::{build_initial_particles, Layout};
pub use neighbours::{GridBounds, NeighbourSearch, SearchGrid};
pub use packing::{pack, Packing, PackingReport};
pub(crate) use pairs::ROWS_PER_CHUNK;
pub use pairs::{Pair, PairTable};
pub use periodic::Periodicity;
