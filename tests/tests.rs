//! End-to-end tests of boresight: one binary, one module per area.

mod chain;
mod edges;
mod hostile;
mod semantic;
mod starid;
