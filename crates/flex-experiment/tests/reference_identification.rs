//! Identification on records of an independent truth model (`tests/reference/vibration/`,
//! see `tests/reference/README.md`): a testbed with a 4-element beam, a 610 N·m/rad hinge,
//! 1.2 % modal damping and gravity, simulated by another implementation and recorded with 2 %
//! gauge noise. Unlike the emulator's own records, these share no code with `flex`, so a wrong
//! mass or stiffness in the multibody model, or a peak picker that takes noise for a mode,
//! fails here.

use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::{analyse_record, identify, FreeParam, RecordAnalysis};
use flex_experiment::records::read_gauge_record;
use flex_multibody::desc::ChainDesc;
use flex_multibody::params::Param;
use flex_multibody::Model;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The truth's parameters, from `truth.json`.
struct Truth {
    frequencies_hz: Vec<f64>,
    damping_ratio: f64,
    hinge_stiffness: f64,
    elements: usize,
}

fn truth() -> Truth {
    let path = root().join("tests/reference/vibration/truth.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    Truth {
        frequencies_hz: v["frequencies_hz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.as_f64().unwrap())
            .collect(),
        damping_ratio: v["damping_ratio"].as_f64().unwrap(),
        hinge_stiffness: v["hinge_stiffness"].as_f64().unwrap(),
        elements: v["beam_elements"].as_u64().unwrap() as usize,
    }
}

/// The planning model `models/testbed.toml` with its beam cut into `elements` elements.
fn planning(elements: usize) -> ChainDesc {
    let mut desc = flex_multibody::file::load_model(&root().join("models/testbed.toml")).unwrap();
    Param::parse(&desc, "elements")
        .unwrap()
        .set(&mut desc, elements as f64)
        .unwrap();
    desc
}

/// The three records analysed with `desc`'s beam and gauges at its thirds.
fn records(desc: &ChainDesc) -> Vec<RecordAnalysis> {
    let est = GaugeEstimator::thirds(Model::new(desc.clone()).beams()[0].fem).unwrap();
    ["pluck", "strike", "slap"]
        .iter()
        .map(|name| {
            let path = root().join(format!("tests/reference/vibration/{name}.csv"));
            analyse_record(&read_gauge_record(&path).unwrap(), &est).unwrap()
        })
        .collect()
}

/// Where a mode of `f` Hz appears in a record sampled at `fs` Hz: folded into [0, fs/2].
fn alias(f: f64, fs: f64) -> f64 {
    (f - fs * (f / fs).round()).abs()
}

/// Every listed frequency must be a mode of the truth (folded at the 50 Hz Nyquist frequency),
/// within 1 %: a noise ripple or the skirt of the first mode would not be.
fn assert_all_are_modes(what: &str, listed: &[f64], truth: &Truth) {
    for &f in listed {
        let nearest = truth
            .frequencies_hz
            .iter()
            .map(|&m| alias(m, 100.0))
            .min_by(|a, b| (a - f).abs().total_cmp(&(b - f).abs()))
            .unwrap();
        assert!(
            (f - nearest).abs() <= 0.01 * nearest,
            "{what}: {f} Hz is no mode of the truth (nearest {nearest} Hz); listed {listed:?}"
        );
    }
}

/// The first frequency within 1 % of the truth's, the hinge stiffness within 2 %, the damping
/// ratio within 15 %, and only true modes listed, ascending, for both the shipped one-element
/// planning model and one with the truth's four elements (the identification fits the hinge so
/// that the model's f₁ equals the measured one; the beam's discretisation moves f₁ by 0.03 %
/// by about 1e-5 only, so both come out within 0.01 % of the true stiffness).
#[test]
fn identification_recovers_the_truth_from_independent_records() {
    let truth = truth();
    let f1 = truth.frequencies_hz[0];
    for elements in [1, truth.elements] {
        let desc = planning(elements);
        let recs = records(&desc);
        for (name, r) in ["pluck", "strike", "slap"].iter().zip(&recs) {
            eprintln!(
                "{elements} element(s), {name}: peaks {:?} Hz, fit f₁ {:.5} Hz, ζ {:.5}",
                r.peaks_hz, r.fit.natural_hz, r.fit.damping_ratio
            );
            assert!(
                (r.peaks_hz[0] - f1).abs() <= 0.01 * f1,
                "{name}: {:?}",
                r.peaks_hz
            );
            assert_all_are_modes(name, &r.peaks_hz, &truth);
        }
        let k = Param::parse(&desc, "hinge.stiffness").unwrap();
        let id = identify(
            &desc,
            &recs,
            &[FreeParam::with_default_bounds(&desc, k).unwrap()],
            &[0.0, 0.0],
        )
        .unwrap();
        let measured = &id.measured_frequencies_hz;
        let stiffness = id.parameters[0].2;
        let errs = [
            measured[0] / f1 - 1.0,
            id.model_frequencies_hz_after[0] / f1 - 1.0,
            stiffness / truth.hinge_stiffness - 1.0,
            id.damping_ratio / truth.damping_ratio - 1.0,
        ];
        eprintln!(
            "{elements} element(s): measured {measured:?} Hz; model f₁ {:.5} → {:.5} Hz; \
             stiffness {stiffness:.3} N·m/rad; ζ {:.5}; relative errors (f₁ measured, f₁ model, \
             stiffness, ζ) {}",
            id.model_frequencies_hz_before[0],
            id.model_frequencies_hz_after[0],
            id.damping_ratio,
            errs.map(|e| format!("{e:+.1e}")).join(", ")
        );
        assert!(
            (id.model_frequencies_hz_before[0] - f1).abs() > 0.02 * f1,
            "the test must start off"
        );
        assert!(errs[0].abs() <= 0.01 && errs[1].abs() <= 0.01, "{errs:?}");
        assert!(errs[2].abs() <= 0.02, "stiffness {stiffness}");
        assert!(errs[3].abs() <= 0.15, "damping ratio {}", id.damping_ratio);
        assert!(measured.windows(2).all(|w| w[0] < w[1]), "{measured:?}");
        assert_all_are_modes("averaged spectrum", measured, &truth);
        // The second mode (22.3 Hz) is excited by the strike and the slap and must be listed.
        assert!(measured.len() >= 2, "{measured:?}");
    }
}

/// A mis-specified model: the hinge held at the planning model's 672 N·m/rad (the truth has
/// 610) and the beam's EI fitted instead. The fit still matches f₁ exactly, so f₁ alone cannot
/// tell; the bias shows in the parameter (EI about 7 % low: the too-stiff hinge is made up by
/// a softer beam) and in the second frequency, which the right model predicts to 0.1 % of the
/// measured peak and the wrong one misses by over 1 % (the table of `flex reproduce`'s report).
#[test]
fn misspecified_hinge_biases_the_fitted_beam_stiffness() {
    let truth = truth();
    let desc = planning(truth.elements);
    let recs = records(&desc);
    let fit = |name: &str| {
        let p = Param::parse(&desc, name).unwrap();
        identify(
            &desc,
            &recs,
            &[FreeParam::with_default_bounds(&desc, p).unwrap()],
            &[0.0, 0.0],
        )
        .unwrap()
    };
    let right = fit("hinge.stiffness");
    let wrong = fit("ei");
    let ei_truth = wrong.parameters[0].1; // the truth's EI is the planning model's
    let ei_bias = wrong.parameters[0].2 / ei_truth - 1.0;
    let f2_measured = right.measured_frequencies_hz[1];
    let f2_err = |id: &flex_experiment::identify::Identification| {
        id.model_frequencies_hz_after[1] / f2_measured - 1.0
    };
    eprintln!(
        "EI fitted with the hinge at 672: {:.3} N·m² (truth {ei_truth:.3}, bias {ei_bias:+.2e}); \
         f₂ {:.4} Hz vs measured {f2_measured:.4} Hz ({:+.2e}); the right model's f₂ {:.4} Hz \
         ({:+.2e}); f₃ {:.3} vs {:.3} Hz",
        wrong.parameters[0].2,
        wrong.model_frequencies_hz_after[1],
        f2_err(&wrong),
        right.model_frequencies_hz_after[1],
        f2_err(&right),
        wrong.model_frequencies_hz_after[2],
        right.model_frequencies_hz_after[2],
    );
    let f1 = truth.frequencies_hz[0];
    assert!((wrong.model_frequencies_hz_after[0] - f1).abs() <= 0.01 * f1);
    assert!(ei_bias < -0.05, "EI bias {ei_bias}");
    assert!(f2_err(&right).abs() < 0.002, "{}", f2_err(&right));
    assert!(f2_err(&wrong) > 0.01, "{}", f2_err(&wrong));
}
