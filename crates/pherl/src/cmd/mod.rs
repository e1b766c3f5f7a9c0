//! One module per subcommand.

pub mod bench;
pub mod demo;
pub mod eval;
pub mod record;
pub mod replay;
pub mod reproduce;
pub mod signals;
pub mod sim;
pub mod sumo;
pub mod sweep;
pub mod train;
