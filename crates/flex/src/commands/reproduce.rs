//! `flex reproduce --out DIR [--quick]`.

use crate::error::CliResult;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(_args: Args) -> CliResult {
    Ok(())
}
