//! Criterion benchmarks of the catalogue (filled in below).
fn main() {}
