//! One module per subcommand.

pub mod compare;
pub mod coupling_map;
pub mod identify;
pub mod modes;
pub mod optimize;
pub mod run_experiment;
pub mod simulate;
