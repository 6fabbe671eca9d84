//! One module per subcommand.

pub mod modes;
pub mod simulate;
