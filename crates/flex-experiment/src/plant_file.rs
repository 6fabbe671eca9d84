//! Plant files (TOML, `plants/*.toml`): the emulated testbed's truth model, damping, sensors,
//! gauges and torque limits. The format is documented in `docs/experiment.md`.

use crate::emulated::{EmulatedConfig, SensorConfig};
use crate::plant::GaugeSite;
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_multibody::file::limits::{read_input, MAX_TOML_BYTES};
use flex_multibody::file::source::{KeyPath, Source};
use flex_multibody::file::{load_referenced_model, FileError};
use flex_multibody::params::Param;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The testbed controller's rate (thesis §4.2.4), Hz.
pub const DEFAULT_CONTROL_RATE: f64 = 4000.0;

/// Highest control rate, Hz (`control_rate`; also the highest sample rate of a vibration
/// test): 25 times the testbed's. Every control period costs at least one RK4 step of the
/// truth model.
pub const MAX_CONTROL_RATE: f64 = 100_000.0;

/// Lowest control rate, Hz: a slower loop is no controller (and 1/rate of a rate near the
/// smallest double is no period).
pub const MIN_CONTROL_RATE: f64 = 1.0;

/// Largest sensor noise (standard deviation) in each sensor's unit (`angle_noise` rad,
/// `rate_noise` rad/s, `gauge_noise` N·m): far above any real sensor's, and low enough that
/// the squares of the gauge readings (the strain-energy estimate) stay finite.
pub const MAX_NOISE: f64 = 1e3;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    model: Option<String>,
    control_rate: Option<f64>,
    damping_ratio: Option<f64>,
    truth: Option<BTreeMap<String, f64>>,
    sensors: Option<RawSensors>,
    gauge: Option<Vec<RawGauge>>,
    torque_limits: Option<BTreeMap<String, f64>>,
    controller: Option<RawGains>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGains {
    kp: Option<BTreeMap<String, f64>>,
    kd: Option<BTreeMap<String, f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    encoder_counts: Option<u64>,
    angle_noise: Option<f64>,
    rate_noise: Option<f64>,
    gauge_noise: Option<f64>,
    seed: Option<u64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGauge {
    link: Option<String>,
    position: Option<f64>,
}

/// Two gauges at 1/3 and 2/3 of every beam of `desc` (thesis §4.2.1), positions in metres.
pub fn default_gauges(desc: &ChainDesc) -> Vec<GaugeSite> {
    let mut out = Vec::new();
    let mut beam = 0;
    for j in &desc.joints {
        if let LinkDesc::Flexible(f) = &j.link {
            out.push(GaugeSite {
                beam,
                x: f.length / 3.0,
            });
            out.push(GaugeSite {
                beam,
                x: 2.0 * f.length / 3.0,
            });
            beam += 1;
        }
    }
    out
}

/// An ideal plant on `desc`: 4000 Hz, no damping, exact sensors, gauges at the thirds, no
/// torque limits (what `run-experiment` uses without `--plant`).
pub fn ideal_plant(desc: &ChainDesc) -> EmulatedConfig {
    EmulatedConfig {
        gauges: default_gauges(desc),
        torque_limits: vec![f64::INFINITY; desc.joints.len()],
        truth: desc.clone(),
        period: 1.0 / DEFAULT_CONTROL_RATE,
        damping_ratio: 0.0,
        sensors: SensorConfig::default(),
        gains: None,
    }
}

/// Reads and validates the plant file at `path` and the model file it names.
pub fn load_plant(path: &Path) -> Result<EmulatedConfig, FileError> {
    let text = read_input(path, MAX_TOML_BYTES, "plant file")?;
    parse_plant(&text, path)
}

/// Parses and validates plant-file text; relative model paths are relative to `path`'s
/// directory.
pub fn parse_plant(text: &str, path: &Path) -> Result<EmulatedConfig, FileError> {
    let src = Source::new(text, path);
    let raw: RawPlant = src.deserialize()?;
    let root = KeyPath::root();
    let model_key = root.key("model");
    let model_name = src.required(
        raw.model,
        &model_key,
        "path of the truth model's base model file",
    )?;
    let (_, mut truth) = load_referenced_model(&src, &model_key, &model_name)?;

    let rate = match raw.control_rate {
        Some(r) => {
            let k = root.key("control_rate");
            let r = src.positive(&k, r, "Hz")?;
            if !(MIN_CONTROL_RATE..=MAX_CONTROL_RATE).contains(&r) {
                return Err(src.error(
                    &k,
                    format!("must lie in [{MIN_CONTROL_RATE}, {MAX_CONTROL_RATE}] Hz, got {r} Hz"),
                ));
            }
            r
        }
        None => DEFAULT_CONTROL_RATE,
    };
    let damping_ratio = match raw.damping_ratio {
        Some(z) => {
            let k = root.key("damping_ratio");
            let z = src.non_negative(&k, z, "")?;
            if z >= 1.0 {
                return Err(src.error(
                    &k,
                    format!("must be below 1 (an underdamped structure), got {z}"),
                ));
            }
            z
        }
        None => 0.0,
    };
    for (name, &value) in raw.truth.iter().flatten() {
        let k = root.key("truth").key(name);
        let p = Param::parse(&truth, name).map_err(|e| src.error(&k, e.to_string()))?;
        p.set(&mut truth, value)
            .map_err(|e| src.error(&k, e.to_string()))?;
    }

    let sensors = match raw.sensors {
        None => SensorConfig::default(),
        Some(rs) => {
            let k = root.key("sensors");
            let nn = |name: &str, v: Option<f64>, unit: &str| -> Result<f64, FileError> {
                let x = v.map_or(Ok(0.0), |x| src.non_negative(&k.key(name), x, unit))?;
                if x > MAX_NOISE {
                    return Err(src.error(
                        &k.key(name),
                        format!("a noise standard deviation of at most {MAX_NOISE} {unit}, got {x} {unit}"),
                    ));
                }
                Ok(x)
            };
            if rs.encoder_counts == Some(0) {
                return Err(src.error(
                    &k.key("encoder_counts"),
                    "must be a positive number of counts per revolution",
                ));
            }
            SensorConfig {
                encoder_counts: rs.encoder_counts,
                angle_noise: nn("angle_noise", rs.angle_noise, "rad")?,
                rate_noise: nn("rate_noise", rs.rate_noise, "rad/s")?,
                gauge_noise: nn("gauge_noise", rs.gauge_noise, "N·m")?,
                seed: rs.seed.unwrap_or(1),
            }
        }
    };

    let names: Vec<&str> = truth.joints.iter().map(|j| j.name.as_str()).collect();
    let joint = |k: &KeyPath, name: &str| {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            src.error(
                k,
                format!(
                    "the model has no joint \"{name}\"; its joints are: {}",
                    names.join(", ")
                ),
            )
        })
    };
    let gauges = match raw.gauge {
        None => default_gauges(&truth),
        Some(list) => {
            let mut out = Vec::new();
            for (i, g) in list.into_iter().enumerate() {
                let k = root.key("gauge").index(i);
                let link = src.required(
                    g.link,
                    &k.key("link"),
                    "joint name of the flexible link the gauge is on",
                )?;
                let j = joint(&k.key("link"), &link)?;
                let beam = truth.joints[..j]
                    .iter()
                    .filter(|jd| matches!(jd.link, LinkDesc::Flexible(_)))
                    .count();
                let LinkDesc::Flexible(f) = &truth.joints[j].link else {
                    return Err(src.error(
                        &k.key("link"),
                        format!(
                            "the link of joint \"{link}\" is rigid; gauges go on flexible links"
                        ),
                    ));
                };
                let pk = k.key("position");
                let pos = src.required(
                    g.position,
                    &pk,
                    "position as a fraction of the beam length, in (0, 1]",
                )?;
                let pos = src.positive(&pk, pos, "")?;
                if pos > 1.0 {
                    return Err(src.error(
                        &pk,
                        format!("must be a fraction of the beam length in (0, 1], got {pos}"),
                    ));
                }
                out.push(GaugeSite {
                    beam,
                    x: pos * f.length,
                });
            }
            out
        }
    };

    let mut torque_limits = vec![f64::INFINITY; truth.joints.len()];
    for (name, &v) in raw.torque_limits.iter().flatten() {
        let k = root.key("torque_limits").key(name);
        torque_limits[joint(&k, name)?] = src.positive(&k, v, "N·m")?;
    }

    // Same shape and rules as a task's [controller] table: every joint in both tables.
    let gains = match raw.controller {
        None => None,
        Some(rc) => {
            let ck = root.key("controller");
            let table = |name: &str,
                         given: Option<BTreeMap<String, f64>>,
                         unit: &str|
             -> Result<Vec<f64>, FileError> {
                let tk = ck.key(name);
                let given = src.required(
                    given,
                    &tk,
                    &format!("table of gains in {unit} by joint name"),
                )?;
                let mut out = vec![f64::NAN; names.len()];
                for (j, &v) in &given {
                    let k = tk.key(j);
                    out[joint(&k, j)?] = if name == "kp" {
                        src.positive(&k, v, unit)?
                    } else {
                        src.non_negative(&k, v, unit)?
                    };
                }
                match out.iter().position(|v| v.is_nan()) {
                    Some(i) => Err(src.missing(
                        &tk.key(names[i]),
                        &format!("gain of joint \"{}\" in {unit}", names[i]),
                    )),
                    None => Ok(out),
                }
            };
            Some(crate::controller::PdGains {
                kp: table("kp", rc.kp, "N·m/rad")?,
                kd: table("kd", rc.kd, "N·m·s/rad")?,
            })
        }
    };

    Ok(EmulatedConfig {
        gains,
        truth,
        period: 1.0 / rate,
        damping_ratio,
        sensors,
        gauges,
        torque_limits,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn plants() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../plants")
    }

    #[test]
    fn testbed_plant_loads() {
        let c = load_plant(&plants().join("testbed.toml")).unwrap();
        assert_eq!(c.period, 1.0 / 4000.0);
        assert_eq!(c.gauges.len(), 2);
        assert!((c.gauges[0].x - 0.5 / 3.0).abs() < 1e-12);
        assert!(c.torque_limits.iter().all(|l| l.is_finite()));
        assert_eq!(c.gains, Some(crate::controller::PdGains::testbed()));
    }

    #[test]
    fn errors_name_the_key() {
        let path = plants().join("inline.toml");
        let cases = [
            ("model = \"nope.toml\"\n", "model"),
            ("model = \"../models/testbed.toml\"\ndamping_ratio = 1.5\n", "damping_ratio"),
            ("model = \"../models/testbed.toml\"\n[truth]\n\"hinge.stifness\" = 1.0\n", "truth.hinge.stifness"),
            ("model = \"../models/testbed.toml\"\n[torque_limits]\nwrist = 3.0\n", "torque_limits.wrist"),
            ("model = \"../models/testbed.toml\"\n[[gauge]]\nlink = \"shoulder\"\nposition = 0.5\n", "gauge[0].link"),
            ("model = \"../models/testbed.toml\"\n[sensors]\nrate_noise = -1.0\n", "sensors.rate_noise"),
            ("model = \"../models/testbed.toml\"\nbogus = 1\n", "bogus"),
            ("model = \"../models/testbed.toml\"\ncontrol_rate = 1e9\n", "control_rate: must lie in [1, 100000] Hz"),
            ("model = \"../models/testbed.toml\"\ncontrol_rate = 1e-320\n", "control_rate: must lie in"),
            ("model = \"../models/testbed.toml\"\n[sensors]\ngauge_noise = 1e300\n", "sensors.gauge_noise: a noise"),
            ("model = \"../models/testbed.toml\"\n[truth]\n\"elbow.elements\" = 1000\n", "truth.elbow.elements"),
            ("model = \"../models/testbed.toml\"\n[controller]\nkp = { shoulder = 1.0, elbow = 1.0 }\nkd = { shoulder = 1.0 }\n", "controller.kd.elbow"),
        ];
        for (text, key) in cases {
            let e = parse_plant(text, &path).unwrap_err();
            assert!(e.to_string().contains(key), "{text:?} gave {e}");
        }
    }
}
