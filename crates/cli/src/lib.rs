//! The operations behind the `boresight` command, one module per command.
//!
//! This is the application layer (cargo's `ops`): each command's `Args` (parsed by clap in
//! `main.rs`) and its `run`, which reads the files, calls the library crates, fans frames out
//! with rayon, shows progress and writes the outputs atomically. `boresight campaign` calls the
//! same [`campaign::run`].

#![allow(clippy::print_stdout, clippy::print_stderr)]

mod atomic;
mod blocks;
pub mod calibrate;
pub mod campaign;
pub mod catalog;
pub mod centroids;
pub mod database;
pub mod evaluate;
mod export;
mod flags;
mod folder;
pub mod gate;
pub mod identify;
mod input;
pub mod monte_carlo;
mod output;
pub mod predict;
mod progress;
mod report;
pub mod solve_image;
pub mod split;
mod streams;
