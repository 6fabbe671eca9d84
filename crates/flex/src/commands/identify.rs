//! `flex identify DATA.csv... --model MODEL --out DIR --free NAMES [--bounds ...]`: natural
//! frequencies and damping from free-vibration records, and the fit of a model's free
//! parameters to the measured first frequency (thesis §4.2.3).

use crate::cancel::Cancel;
use crate::error::{CliError, CliResult};
use crate::output::{write_atomic, write_json, ResultDir};
use crate::plot::experiment::slope_spectra;
use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::{analyse_record, identify, FreeParam};
use flex_experiment::model_toml::to_model_toml;
use flex_experiment::records::read_gauge_record;
use flex_multibody::file::load_model;
use flex_multibody::params::{with_measured_damping, Param};
use flex_multibody::Model;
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
    /// Free parameters, comma-separated: hinge.stiffness, hinge.inertia, hinge.radius, ei,
    /// mass_per_length, mass (prefix `<joint>.` when ambiguous).
    #[arg(long, value_delimiter = ',')]
    pub free: Vec<String>,
    /// Bounds, comma-separated `name=lo:hi` (default [v/20, 20v]; radius [0, beam length]).
    #[arg(long, value_delimiter = ',')]
    pub bounds: Vec<String>,
    /// Gauge positions as fractions of the (last) beam's length (thesis: 1/3, 2/3).
    #[arg(long, value_delimiter = ',', num_args = 2, default_values_t = [1.0 / 3.0, 2.0 / 3.0])]
    pub gauges: Vec<f64>,
    /// Joint angles of the test, degrees, one per joint (default all 0).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub at: Option<Vec<f64>>,
}

pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let desc = load_model(&args.model)?;
    let names: Vec<&str> = args
        .free
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    if names.is_empty() {
        return Err(CliError::Input(format!(
            "no free parameters: name them with --free, e.g. --free hinge.stiffness (model {})",
            args.model.display()
        )));
    }
    let mut free = Vec::new();
    for n in &names {
        let p = Param::parse(&desc, n)?;
        free.push(FreeParam::with_default_bounds(&desc, p)?);
    }
    for b in args.bounds.iter().filter(|b| !b.trim().is_empty()) {
        let bad = || CliError::Input(format!("--bounds: `{b}` is not name=lo:hi"));
        let (name, range) = b.split_once('=').ok_or_else(bad)?;
        let (lo, hi) = range.split_once(':').ok_or_else(bad)?;
        let (lo, hi): (f64, f64) = (
            lo.trim().parse().map_err(|_| bad())?,
            hi.trim().parse().map_err(|_| bad())?,
        );
        let p = Param::parse(&desc, name)?;
        let f = free.iter_mut().find(|f| f.param == p).ok_or_else(|| {
            CliError::Input(format!(
                "--bounds: {name} is not among the --free parameters"
            ))
        })?;
        f.lo = lo;
        f.hi = hi;
    }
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
    let model = Model::new(desc.clone());
    let beam = model
        .beams()
        .last()
        .ok_or_else(|| {
            CliError::Input(format!(
                "{}: the model has no flexible link",
                args.model.display()
            ))
        })?
        .fem;
    let est = GaugeEstimator::new(
        beam,
        args.gauges[0] * beam.length,
        args.gauges[1] * beam.length,
    )?;
    let records = args
        .data
        .iter()
        .map(|path| Ok((path, read_gauge_record(path)?)))
        .collect::<CliResult<Vec<_>>>()?;
    let out = ResultDir::create(&args.out, args.force, "identify")?;
    let mut analyses = Vec::new();
    for (path, rec) in &records {
        cancel.check()?;
        let a = analyse_record(rec, &est).map_err(|e| prefix(path, e))?;
        analyses.push(a);
    }
    cancel.check()?;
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
    let summary = serde_json::json!({
        "measured_frequencies_hz": id.measured_frequencies_hz,
        "damping_ratio": id.damping_ratio,
        "link_damping_ratio": link_damping,
        "model_frequencies_hz_before": id.model_frequencies_hz_before,
        "model_frequencies_hz_after": id.model_frequencies_hz_after,
        "parameters": params,
        "records": records,
    });
    write_json(&out.join("summary.json"), &summary)?;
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
    slope_spectra(&out.join("psd.svg"), &spectra)?;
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

fn prefix(
    path: &std::path::Path,
    e: flex_experiment::ExperimentError,
) -> flex_experiment::ExperimentError {
    match e {
        flex_experiment::ExperimentError::Input(m) => {
            flex_experiment::ExperimentError::Input(format!("{}: {m}", path.display()))
        }
        other => other,
    }
}
