//! One module per subcommand: its clap arguments and its runner, which does the
//! I/O and calls the libraries.

pub mod calibrate;
mod calibrate_aiding;
pub mod demo;
pub mod eval;
pub mod monitor;
pub mod node;
pub mod params;
pub mod replay;
pub mod train;
