//! # mca-table: the explicit MPC's look-up table, online
//!
//! What a controller needs of the explicit MPC and nothing more (no LP or QP solver, no
//! Clarabel): the problem a table was built from ([`LinearMpc`]), the table
//! ([`Table`]: per block, regions `H q <= k` with affine laws `U = F q + g`), its file format,
//! the validation of every index, count and dimension when a file is read (so that no file can
//! make a lookup panic), and point location, which allocates nothing. Building a table is the
//! offline crate's, `mca-explicit`.
#![warn(missing_docs)]

pub mod config;
pub mod mpc;
pub mod safe;
pub mod table;

pub use config::ExplicitConfig;
pub use mpc::LinearMpc;
pub use safe::{ChainPolytope, SafeTable};
pub use table::{
    differences, Lookup, Node, Table, TableBlock, TableError, TableMeta, TableRegion,
    FORMAT_VERSION, LOOKUP_TOL, MAX_BLOCKS, MAX_BLOCK_PARAMS,
};
