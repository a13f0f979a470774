//! The calibration objective: the twin of a rig with its free parameters set, run at each
//! recording's operating point, compared feature by feature with the recordings.

use super::fit::Objective;
use super::signature::{Feature, Signals, Signature, signature};
use super::{CalibrateError, FreeParameter};
use crate::scenario::{Label, RigSpec, simulate_run};
use crate::study::patch_value;

/// One matched feature of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetFeature {
    /// The feature.
    pub feature: Feature,
    /// Its recorded value.
    pub recorded: f64,
    /// One unit of misfit (same unit as the feature), > 0.
    pub tolerance: f64,
}

/// One recording to match.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Recording id (content hash).
    pub recording_id: String,
    /// Speed setpoint of the run that reproduces it (rpm); `None`: the rig file's (or a free
    /// parameter's) value.
    pub setpoint_rpm: Option<f64>,
    /// The features matched.
    pub features: Vec<TargetFeature>,
}

/// The twin of a rig file against a set of recordings.
#[derive(Debug, Clone)]
pub struct RigObjective {
    /// The rig file as TOML, its string inline.
    pub document: toml::Value,
    /// Free parameters, in unit-coordinate order.
    pub parameters: Vec<FreeParameter>,
    /// Recordings to match.
    pub targets: Vec<Target>,
    /// Simulated duration per run (s), after `warmup_s`.
    pub duration_s: f64,
    /// Discarded start transient (s).
    pub warmup_s: f64,
    /// Seed of the runs' sensor noise.
    pub seed: u64,
}

impl RigObjective {
    /// The rig file with the parameters at unit coordinates `u`, as TOML and as a checked rig.
    pub fn rig_at(&self, u: &[f64]) -> Result<(toml::Value, RigSpec), CalibrateError> {
        let mut doc = self.document.clone();
        for (p, &x) in self.parameters.iter().zip(u) {
            patch_value(&mut doc, &p.key, &toml::Value::Float(p.value(x)))
                .map_err(|e| CalibrateError::Rig(e.to_string()))?;
        }
        let rig = parse_rig(doc.clone())?;
        Ok((doc, rig))
    }

    /// The simulated signature of `target` on `rig`, and the run's signals for plotting.
    pub fn simulate(&self, rig: &RigSpec, target: &Target) -> Result<(Signature, SimulatedSignals), String> {
        let mut rig = rig.clone();
        if let Some(rpm) = target.setpoint_rpm {
            rig.operating.rpm = rpm;
        }
        let options = rig.run_options(self.duration_s, self.warmup_s).map_err(|e| e.to_string())?;
        // The intended label is never compared here: calibration runs are not labelled data.
        let sample = rig.sample(Label::Normal, self.seed);
        let run = simulate_run(&rig.string, &sample, &options, &[])?;
        let needs_torque = target.features.iter().any(|f| f.feature.needs() == Some(super::Channel::SurfaceTorque));
        let needs_bit = target.features.iter().any(|f| f.feature.needs() == Some(super::Channel::BitSpeed));
        let signals = SimulatedSignals {
            rate_hz: options.timing.sample_rate_hz,
            t_s: run.surface.t_s,
            rotary_speed: run.surface.rotary_speed_rad_s,
            surface_torque: run.surface.surface_torque_nm,
            bit_speed: run.downhole.bit_speed,
        };
        let n = signals.rotary_speed.len().min(signals.surface_torque.len()).min(signals.bit_speed.len());
        let sig = signature(&Signals {
            rate_hz: signals.rate_hz,
            rotary_speed: &signals.rotary_speed[..n],
            surface_torque: needs_torque.then_some(&signals.surface_torque[..n]),
            bit_speed: needs_bit.then_some(&signals.bit_speed[..n]),
        })
        .map_err(|e| format!("simulated run: {e}"))?;
        Ok((sig, signals))
    }

    /// Residuals of one target against a simulated signature, in target-feature order.
    pub fn target_residuals(target: &Target, simulated: &Signature) -> Vec<f64> {
        target.features.iter().map(|f| f.residual(simulated.get(f.feature).unwrap_or(f64::NAN))).collect()
    }
}

impl TargetFeature {
    /// (simulated − recorded) / tolerance; phases wrap, so −3.1 against 3.1 rad is 0.08 rad off,
    /// not 6.2.
    pub fn residual(&self, simulated: f64) -> f64 {
        let d = simulated - self.recorded;
        let d = if self.feature == Feature::TorqueSpeedPhase {
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        } else {
            d
        };
        d / self.tolerance
    }
}

impl Objective for RigObjective {
    fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, String> {
        let (_, rig) = self.rig_at(u).map_err(|e| e.to_string())?;
        let mut out = Vec::new();
        for t in &self.targets {
            let (sig, _) = self.simulate(&rig, t)?;
            out.extend(Self::target_residuals(t, &sig));
        }
        Ok(out)
    }
}

/// The simulated signals of a run (for the recorded-versus-simulated overlay).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimulatedSignals {
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Surface speed (rad/s).
    pub rotary_speed: Vec<f64>,
    /// Surface torque (N·m).
    pub surface_torque: Vec<f64>,
    /// Bit speed (rad/s).
    pub bit_speed: Vec<f64>,
}

/// Deserialises and checks a rig document.
pub fn parse_rig(doc: toml::Value) -> Result<RigSpec, CalibrateError> {
    let rig: RigSpec = doc.try_into().map_err(|e: toml::de::Error| CalibrateError::Rig(e.to_string()))?;
    rig.check().map_err(|e| CalibrateError::Rig(e.to_string()))?;
    Ok(rig)
}
