//! One module per subcommand.

pub mod modes;
pub mod compare;
pub mod optimize;
pub mod simulate;
pub mod coupling_map;
pub mod run_experiment;
pub mod identify;
