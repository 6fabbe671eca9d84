//! Figures of the experiment side: a run on the plant (thesis figs. 4.10–4.12 and 4.14) and
//! the spectra of vibration records (fig. 4.3).

use super::{joint_colour, Axis, LineChart, Series, PALETTE};
use flex_experiment::identify::RecordAnalysis;
use flex_experiment::run::Analysis;
use flex_experiment::trajectory::DesiredTrajectory;

/// Figs. 4.10–4.12: per joint of `joints` (chain order), the model (commanded) rate of
/// `desired`, solid, and the experimental rate (encoder differences), dashed, in the joint's
/// colour, for the run of the task `task`.
pub fn joint_rates(
    task: &str,
    joints: &[String],
    desired: &DesiredTrajectory,
    analysis: &Analysis,
) -> LineChart {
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
            joint_colour(j),
        ));
        series.push(
            Series::new(
                format!("{name} experiment"),
                analysis.rates_fd[j].clone(),
                joint_colour(j),
            )
            .dashed(),
        );
    }
    LineChart::new(
        format!("{task}: model and experimental joint rates"),
        Axis::linear("t (s)"),
        Axis::linear("joint rate (rad/s)"),
        series,
    )
}

/// Fig. 4.14: the strain energy estimated from the gauges, with fig. 4.13's model curve
/// (t s, J) when the trajectory file carries it.
pub fn strain_energy(task: &str, analysis: &Analysis, model: Option<Vec<(f64, f64)>>) -> LineChart {
    let mut energy = vec![Series::new(
        "experiment (gauges, eq. 4.5)",
        analysis.strain_energy.clone(),
        PALETTE[1],
    )];
    if let Some(model) = model {
        energy.push(Series::new("model", model, PALETTE[0]));
    }
    LineChart::new(
        format!("{task}: strain energy"),
        Axis::linear("t (s)"),
        Axis::linear("strain energy (J)"),
        energy,
    )
}

/// Fig. 4.3: the PSD of the tip slope on a log axis, one curve per (label, record).
pub fn slope_spectra(records: &[(String, &RecordAnalysis)]) -> LineChart {
    let series: Vec<Series> = records
        .iter()
        .enumerate()
        .map(|(k, (label, a))| {
            let pts = a
                .slope_psd
                .freq
                .iter()
                .zip(&a.slope_psd.psd)
                .skip(1)
                .filter(|(_, &v)| v > 0.0)
                .map(|(&f, &v)| (f, v))
                .collect();
            Series::new(label.clone(), pts, PALETTE[k % PALETTE.len()])
        })
        .collect();
    LineChart::new(
        "Power spectral density of the tip slope",
        Axis::linear("frequency (Hz)"),
        Axis::log("PSD of the tip slope (rad²/Hz, log scale)"),
        series,
    )
}
