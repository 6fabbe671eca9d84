//! One module per subcommand, and the options they share.

pub mod animate;
pub mod compare;
pub mod coupling_map;
pub mod identify;
pub mod modes;
pub mod optimize;
pub mod reproduce;
pub mod run_experiment;
pub mod simulate;

use flex_multibody::file::overrides::Override;

/// `--set KEY=VALUE`: overrides of task and model values, shared by every command that reads a
/// task or model file ([`flex_multibody::file::overrides`]).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SetArgs {
    /// Override a value of the task or model file, KEY=VALUE (repeatable), e.g. `--set
    /// duration=3 --set model.joint[1].link.elements=2`. Keys as in the files' error messages;
    /// a task's `model.` keys go to the model it names. Checked like the file's own values.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Override>,
}

impl SetArgs {
    /// The overrides as written, for summary.json's `set`.
    pub fn texts(&self) -> Vec<String> {
        self.set.iter().map(|o| o.text.clone()).collect()
    }
}
