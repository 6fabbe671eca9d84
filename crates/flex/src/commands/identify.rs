//! `flex identify DATA.csv... --model MODEL --out DIR [--free NAMES [--bounds ...]]`: natural
//! frequencies and damping from free-vibration records, the model's own frequencies beside
//! them, and with `--free` the fit of the model's free parameters to the measured first
//! frequency (thesis §4.2.3).

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_atomic, write_json, ResultDir};
use crate::plot::experiment::slope_spectra;
use crate::plot::Drawn;
use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::{
    analyse_record_file, apply_bounds, free_params, identify, measure, model_frequencies,
};
use flex_experiment::model_toml::to_model_toml;
use flex_multibody::file::load_model_with;
use flex_multibody::params::with_measured_damping;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Free-vibration records: CSV with a `t` column (s, uniform) and two gauge columns (N·m).
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// The model whose parameters are fitted (TOML).
    #[arg(long)]
    pub model: PathBuf,
    /// Output directory (created if needed; replaced as a whole).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
    /// Free parameters to fit, comma-separated: hinge.stiffness, hinge.inertia, hinge.radius,
    /// ei, mass_per_length, mass (prefix `<joint>.` when ambiguous). Without it the command
    /// only measures frequencies and damping and lists the model's frequencies beside them.
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
    /// Bounds, comma-separated `name=lo:hi` (default [v/20, 20v]; radius [0, beam length]).
    #[arg(long, value_delimiter = ',')]
    pub bounds: Vec<String>,
    /// Gauge positions as fractions of the (last) beam's length (thesis: 1/3, 2/3).
    #[arg(long, value_delimiter = ',', default_values_t = [1.0 / 3.0, 2.0 / 3.0])]
    pub gauges: Vec<f64>,
    /// Joint angles of the test, degrees, one per joint (default all 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub at: Option<Vec<f64>>,
    #[command(flatten)]
    pub overrides: SetArgs,
}

pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let desc = load_model_with(&args.model, &args.overrides.set)?;
    if args.gauges.len() != 2
        || args
            .gauges
            .iter()
            .any(|g| !(g.is_finite() && *g > 0.0 && *g <= 1.0))
    {
        return Err(CliError::Input(format!(
            "--gauges: need two positions along the beam as fractions in (0, 1], comma-separated (e.g. 0.3333,0.6667), got {:?}",
            args.gauges
        )));
    }
    let names: Vec<&str> = args
        .free
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    if names.is_empty() && !args.bounds.iter().all(|b| b.trim().is_empty()) {
        return Err(CliError::Input(
            "--bounds: only with --free (the parameters the bounds are for)".into(),
        ));
    }
    let mut bounds = Vec::new();
    for b in args.bounds.iter().filter(|b| !b.trim().is_empty()) {
        let bad = || CliError::Input(format!("--bounds: `{b}` is not name=lo:hi"));
        let (name, range) = b.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        bounds.push((
            name.to_string(),
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        ));
    }
    let mut free = free_params(&desc, &names)?;
    apply_bounds(&desc, &mut free, &bounds)
        .map_err(|e| CliError::Input(format!("--bounds: {e}")))?;
    let m = desc.joints.len();
    let q_r: Vec<f64> = match &args.at {
        Some(a) if a.len() == m && a.iter().all(|v| v.is_finite()) => {
            a.iter().map(|d| d.to_radians()).collect()
        }
        Some(a) => {
            return Err(CliError::Input(format!(
                "--at: need {m} finite angles in degrees, got {}",
                a.len()
            )))
        }
        None => vec![0.0; m],
    };
    let est = GaugeEstimator::on_last_beam(&desc, [args.gauges[0], args.gauges[1]]).map_err(
        |e| match e {
            flex_experiment::ExperimentError::Input(m) => {
                CliError::Input(format!("{}: {m}", args.model.display()))
            }
            e => e.into(),
        },
    )?;
    let mut analyses = Vec::new();
    for path in &args.data {
        cancel.check()?;
        analyses.push(analyse_record_file(path, &est)?);
    }
    cancel.check()?;
    let records: Vec<serde_json::Value> = args
        .data
        .iter()
        .zip(&analyses)
        .map(|(p, a)| {
            serde_json::json!({
                "file": p.display().to_string(),
                "peaks_hz": a.peaks_hz,
                "fit": {"natural_hz": a.fit.natural_hz, "damping_ratio": a.fit.damping_ratio, "rms_residual_rad": a.fit.rms_residual},
            })
        })
        .collect();
    // Fig. 4.3: PSD of the tip slope, one curve per record, on a log scale.
    let spectra: Vec<(String, &_)> = args
        .data
        .iter()
        .map(|p| {
            p.file_stem().map_or_else(
                || p.display().to_string(),
                |s| s.to_string_lossy().into_owned(),
            )
        })
        .zip(&analyses)
        .collect();
    // Everything computed before anything is written.
    let id = if free.is_empty() {
        None
    } else {
        let id = identify(&desc, &analyses, &free, &q_r)?;
        // The measured damping goes into the identified model as its last link's structural
        // damping (the ratio that gives the model's first mode the measured one).
        let identified = with_measured_damping(&id.desc, id.damping_ratio, &q_r)?;
        let link_damping = identified
            .joints
            .iter()
            .rev()
            .find_map(|j| match &j.link {
                flex_multibody::desc::LinkDesc::Flexible(f) => Some(f.damping_ratio),
                flex_multibody::desc::LinkDesc::Rigid(_) => None,
            })
            .unwrap_or(0.0);
        Some((id, identified, link_damping))
    };
    let m = measure(&analyses)?;
    let model_hz = model_frequencies(&desc, &q_r)?;
    let out = ResultDir::create(&args.out, args.force, "identify")?;
    let mut figures = Drawn::default();
    figures.add(out.join("psd.svg"), &slope_spectra(&spectra))?;
    let Some((id, identified, link_damping)) = id else {
        let summary = serde_json::json!({
            "model_file": args.model.display().to_string(),
            "set": args.overrides.texts(),
            "measured_frequencies_hz": m.measured_frequencies_hz,
            "damping_ratio": m.damping_ratio,
            "model_frequencies_hz_before": model_hz,
            "parameters": {},
            "records": records,
        });
        write_json(&out.join("summary.json"), &summary)?;
        figures.place()?;
        out.commit(cancel)?;
        println!(
            "measured frequencies {} Hz, damping ratio {:.4}; model {} Hz (no --free: nothing fitted)",
            list_hz(&m.measured_frequencies_hz),
            m.damping_ratio,
            list_hz(&model_hz)
        );
        return Ok(());
    };
    let comment = format!(
        "Identified by `flex identify` from {} record(s) ({}); base model {}.\nFitted: {}; damping_ratio {:.6} (measured first-mode ratio {:.6}).",
        args.data.len(),
        args.data
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        args.model.display(),
        id.parameters
            .iter()
            .map(|(n, b, a, _)| format!("{n} {b} -> {a}"))
            .collect::<Vec<_>>()
            .join(", "),
        link_damping,
        id.damping_ratio
    );
    write_atomic(
        &out.join("identified.toml"),
        to_model_toml(&identified, &comment).as_bytes(),
    )?;
    let params: serde_json::Map<String, serde_json::Value> = id
        .parameters
        .iter()
        .map(|(n, b, a, at)| {
            (
                n.clone(),
                serde_json::json!({"before": b, "after": a, "at_bound": at}),
            )
        })
        .collect();
    let summary = serde_json::json!({
        "model_file": args.model.display().to_string(),
        "set": args.overrides.texts(),
        "measured_frequencies_hz": id.measured_frequencies_hz,
        "damping_ratio": id.damping_ratio,
        "link_damping_ratio": link_damping,
        "model_frequencies_hz_before": id.model_frequencies_hz_before,
        "model_frequencies_hz_after": id.model_frequencies_hz_after,
        "parameters": params,
        "records": records,
    });
    write_json(&out.join("summary.json"), &summary)?;
    figures.place()?;
    out.commit(cancel)?;
    println!(
        "measured first frequency {:.4} Hz, damping ratio {:.4}; model {:.4} → {:.4} Hz; {}",
        id.measured_frequencies_hz
            .first()
            .copied()
            .unwrap_or(f64::NAN),
        id.damping_ratio,
        id.model_frequencies_hz_before[0],
        id.model_frequencies_hz_after[0],
        id.parameters
            .iter()
            .map(|(n, _, a, _)| format!("{n} = {a:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn list_hz(v: &[f64]) -> String {
    v.iter()
        .map(|f| format!("{f:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}
