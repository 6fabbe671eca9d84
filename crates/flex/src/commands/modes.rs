//! `flex modes MODEL [--at DEG,DEG,...] [--json]`: natural frequencies with the joints locked.

use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use flex_multibody::file::load_model_with;
use flex_multibody::{GravityStiffness, Model};
use std::path::PathBuf;

/// The options of `flex modes`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file (TOML).
    pub model: PathBuf,
    /// Joint angles in degrees, comma-separated, one per joint (default: all zero).
    // Hyphen values, not just negative numbers: clap tests the whole `-90,0` as one number.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub at: Option<Vec<f64>>,
    /// Leave out gravity's linearised stiffness (structural frequencies of K and M_ee alone).
    #[arg(long)]
    pub no_gravity_stiffness: bool,
    /// Print `{"frequencies_hz": [...]}` on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// Runs `flex modes`: exit 2 ([`CliError::Input`]) for a broken model or a bad `--at`, exit 1
/// ([`CliError::Failed`]) if the eigenproblem fails (e.g. the linearised arm buckles).
pub fn run(args: Args) -> CliResult {
    let desc = load_model_with(&args.model, &args.overrides.set)?;
    let m = desc.joints.len();
    let at = args.at.unwrap_or_else(|| vec![0.0; m]);
    if at.len() != m {
        return Err(CliError::Input(format!(
            "--at: {} has {m} joints ({}), got {} angles",
            args.model.display(),
            desc.joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            at.len()
        )));
    }
    for (j, &deg) in desc.joints.iter().zip(&at) {
        if !deg.is_finite() {
            return Err(CliError::Input(format!(
                "--at: angle of joint {} is not finite",
                j.name
            )));
        }
        if let Some((lo, hi)) = j.limits {
            let rad = deg.to_radians();
            if rad < lo || rad > hi {
                return Err(CliError::Input(format!(
                    "--at: joint {} at {deg}° is outside its limits [{}°, {}°]",
                    j.name,
                    lo.to_degrees(),
                    hi.to_degrees()
                )));
            }
        }
    }
    let model = Model::new(desc);
    let q: Vec<f64> = at.iter().map(|d| d.to_radians()).collect();
    let gravity = if args.no_gravity_stiffness {
        GravityStiffness::Exclude
    } else {
        GravityStiffness::Include
    };
    let mut ws = model.workspace();
    let modes = model
        .natural_modes(&mut ws, &q, gravity)
        .map_err(|e| CliError::Failed(format!("{}: {e}", args.model.display())))?;
    if args.json {
        let out = serde_json::json!({ "frequencies_hz": modes.frequencies_hz });
        println!("{out}");
    } else {
        println!(
            "# {} at ({}) deg",
            model.desc().name,
            at.iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        println!("mode  frequency_hz");
        for (i, f) in modes.frequencies_hz.iter().enumerate() {
            println!("{:>4}  {f:.6}", i + 1);
        }
    }
    Ok(())
}
