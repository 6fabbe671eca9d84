//! One module per subcommand.

pub mod modes;
pub mod simulate;
pub mod run_experiment;
pub mod identify;
pub mod coupling_map;
