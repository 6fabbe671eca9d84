//! Figures of the experiment side: a run on the plant (thesis figs. 4.10–4.12 and 4.14) and
//! the spectra of vibration records (fig. 4.3).

use super::{line_chart, Series};
use crate::error::CliResult;
use flex_experiment::identify::RecordAnalysis;
use flex_experiment::run::Analysis;
use flex_experiment::trajectory::DesiredTrajectory;
use std::path::Path;

/// Figs. 4.10–4.12: per joint of `joints`, the model (commanded) rate of `desired` and the
/// experimental rate (encoder differences) of the run of the task `task`.
pub fn joint_rates(
    path: &Path,
    task: &str,
    joints: &[String],
    desired: &DesiredTrajectory,
    analysis: &Analysis,
) -> CliResult {
    let mut series = Vec::new();
    for (j, name) in joints.iter().enumerate() {
        series.push(Series::new(
            format!("{name} model"),
            desired
                .t
                .iter()
                .copied()
                .zip(desired.qd[j].iter().copied())
                .collect(),
        ));
        series.push(Series::new(
            format!("{name} experiment"),
            analysis.rates_fd[j].clone(),
        ));
    }
    line_chart(
        path,
        &format!("{task}: model and experimental joint rates"),
        "t (s)",
        "joint rate (rad/s)",
        &series,
    )
}

/// Fig. 4.14: the strain energy estimated from the gauges, with fig. 4.13's model curve
/// (t s, J) when the trajectory file carries it.
pub fn strain_energy(
    path: &Path,
    task: &str,
    analysis: &Analysis,
    model: Option<Vec<(f64, f64)>>,
) -> CliResult {
    let mut energy = vec![Series::new(
        "experiment (gauges, eq. 4.5)",
        analysis.strain_energy.clone(),
    )];
    if let Some(model) = model {
        energy.push(Series::new("model", model));
    }
    line_chart(
        path,
        &format!("{task}: strain energy"),
        "t (s)",
        "strain energy (J)",
        &energy,
    )
}

/// Fig. 4.3: the PSD of the tip slope on a log scale, one curve per (label, record).
pub fn slope_spectra(path: &Path, records: &[(String, &RecordAnalysis)]) -> CliResult {
    let series: Vec<Series> = records
        .iter()
        .map(|(label, a)| {
            let pts = a
                .slope_psd
                .freq
                .iter()
                .zip(&a.slope_psd.psd)
                .skip(1)
                .filter(|(_, &v)| v > 0.0)
                .map(|(&f, &v)| (f, v.log10()))
                .collect();
            Series::new(label.clone(), pts)
        })
        .collect();
    line_chart(
        path,
        "Power spectral density of the tip slope",
        "frequency (Hz)",
        "log10 PSD (rad²/Hz)",
        &series,
    )
}
