//! `flex modes MODEL [--at DEG,DEG,...] [--json] [--out DIR]`: natural frequencies, damping
//! ratios and (with `--out`) mode shapes with the joints locked.

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_atomic, ResultDir};
use crate::plot::{Axis, LineChart, Series, PALETTE};
use flex_multibody::file::load_model_with;
use flex_multibody::{GravityStiffness, Model, Modes};
use std::path::{Path, PathBuf};

/// Samples of each mode shape per beam in modes.csv, root to tip.
const SHAPE_POINTS: usize = 21;

/// Modes drawn in modes.svg.
const PLOTTED_MODES: usize = 4;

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
    /// Print `{"frequencies_hz": [...], "damping_ratios": [...]}` on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub overrides: SetArgs,
    /// Also write modes.csv (frequencies, damping ratios and shape samples along every beam)
    /// and modes.svg (the first mode shapes) into this directory (created if needed).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
}

/// Runs `flex modes`: exit 2 ([`CliError::Input`]) for a broken model or a bad `--at`, exit 1
/// ([`CliError::Failed`]) if the eigenproblem fails (e.g. the linearised arm buckles).
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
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
    cancel.check()?;
    if let Some(dir) = &args.out {
        let out = ResultDir::create(dir, args.force, "modes")?;
        write_shapes(out.path(), &model, &modes, &at)?;
        out.commit(cancel)?;
    }
    if args.json {
        let out = serde_json::json!({
            "frequencies_hz": modes.frequencies_hz,
            "damping_ratios": modes.damping_ratios,
        });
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
        println!("mode  frequency_hz  damping_ratio");
        for (i, (f, z)) in modes
            .frequencies_hz
            .iter()
            .zip(&modes.damping_ratios)
            .enumerate()
        {
            println!("{:>4}  {f:.6}  {z:.6}", i + 1);
        }
    }
    Ok(())
}

/// modes.csv and modes.svg in `dir`: one CSV row per mode and sample point (mode number,
/// frequency Hz, damping ratio, joint of the beam's link, x m from the beam root, normalised
/// displacement and beam deflection), and the first [`PLOTTED_MODES`] shapes drawn.
fn write_shapes(dir: &Path, model: &Model, modes: &Modes, at: &[f64]) -> CliResult {
    let failed = |e: flex_multibody::DynamicsError| {
        CliError::Failed(format!("{}: mode shapes: {e}", dir.display()))
    };
    let names: Vec<&str> = model.joint_names().collect();
    let mut w = csv::Writer::from_writer(Vec::new());
    let csv_err = |e: csv::Error| CliError::Failed(format!("{}: {e}", dir.display()));
    w.write_record([
        "mode",
        "frequency_hz",
        "damping_ratio",
        "joint",
        "x_m",
        "displacement",
        "deflection",
    ])
    .map_err(csv_err)?;
    let mut series = Vec::new();
    for (i, (&f, &z)) in modes
        .frequencies_hz
        .iter()
        .zip(&modes.damping_ratios)
        .enumerate()
    {
        let samples = model.mode_shape(modes, i, SHAPE_POINTS).map_err(failed)?;
        for p in &samples {
            let joint = names[model.beams()[p.beam].link];
            w.write_record([
                (i + 1).to_string(),
                format!("{f:.12e}"),
                format!("{z:.12e}"),
                joint.to_string(),
                format!("{:.12e}", p.x),
                format!("{:.12e}", p.displacement),
                format!("{:.12e}", p.deflection),
            ])
            .map_err(csv_err)?;
        }
        if i < PLOTTED_MODES {
            for b in 0..model.beams().len() {
                let joint = names[model.beams()[b].link];
                let label = if model.beams().len() > 1 {
                    format!("mode {} ({f:.3} Hz), link {joint}", i + 1)
                } else {
                    format!("mode {} ({f:.3} Hz)", i + 1)
                };
                let pts = samples
                    .iter()
                    .filter(|p| p.beam == b)
                    .map(|p| (p.x, p.displacement))
                    .collect();
                let colour = PALETTE[series.len() % PALETTE.len()];
                series.push(Series::new(label, pts, colour));
            }
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| CliError::Failed(format!("{}: {e}", dir.display())))?;
    write_atomic(&dir.join("modes.csv"), &bytes)?;
    crate::plot::save(
        &dir.join("modes.svg"),
        &LineChart::new(
            format!(
                "{}: mode shapes at ({}) deg",
                model.desc().name,
                at.iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Axis::linear("position along the beam (m)"),
            Axis::linear("displacement (normalised)"),
            series,
        ),
    )
}
