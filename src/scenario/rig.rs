//! A rig description: everything that makes one rig, in one place (tracker issue 18).
//!
//! A [`RigSpec`] holds the string (the [`StringSpec`] of `datasets/strings/`), the drive (geared
//! DC motor and speed controller: explicit gains or a stiff/soft preset), the nominal bit–rock or
//! brake law, the nominal operating point and the surface sensors. The built-in rigs and a generic
//! torsional test rig are templates in `datasets/rigs/` (documented line by line there and in
//! docs/your_rig.md). [`RigSpec::sample`] and [`RigSpec::run_options`] turn it into the
//! [`ScenarioSample`] and [`RunOptions`] of one twin run, which is what `calibrate` simulates.
//!
//! Library code: no I/O. A rig file that names its string by path is resolved by the caller
//! before it is deserialised (`stages::io::rig`).

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::error::{Result, ScenarioError, require_non_negative, require_positive};
use super::label::{Label, LabelThresholds};
use super::metrics::MetricSettings;
use super::run::{RunOptions, RunTiming};
use super::sensors::ChannelNoise;
use super::spec::{Rig, ScenarioSample};
use super::top_drive::{DcMotor, SpeedController, TopDriveParams, torsional_impedance};
use super::twin::TwinSettings;
use crate::physics::StringSpec;
use crate::recordings::ChannelSelection;

/// One rig, as a user describes it. Deserialise-only like [`StringSpec`]: a calibrated rig
/// file is written by patching the parsed TOML document, which keeps the user's layout.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigSpec {
    /// Rig name (used in run ids and reports).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// How the weight on bit is applied: `lab_rig` (a spring platform or actuator pressing the
    /// bit or brake down; also the torsional test rigs) or `field_string` (hook load, auto-driller).
    pub kind: Rig,
    /// The mechanical string (the format of `datasets/strings/*.toml`).
    pub string: StringSpec,
    /// Motor, gearbox and speed controller.
    pub drive: DriveSpec,
    /// Nominal bit–rock (or brake) friction law.
    pub bit_rock: BitRockSpec,
    /// Nominal operating point.
    pub operating: OperatingPoint,
    /// Surface sensors.
    #[serde(default)]
    pub sensors: SensorSpec,
}

/// The drive: geared DC motor, extra output inertia and speed controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// Motor and gearbox; the torque limit is `gear_ratio · torque_constant · max_current`.
    pub motor: DcMotor,
    /// Output-side inertia besides the reflected rotor (gearbox, chuck, upper disc) (kg·m²), ≥ 0.
    pub gearbox_inertia: f64,
    /// Speed controller.
    pub controller: ControllerSpec,
}

/// How the speed controller's gains are given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// Explicit PI gains on the output side.
    Gains {
        /// k_p (N·m·s/rad).
        kp: f64,
        /// k_i (N·m/rad).
        ki: f64,
        /// Inner current-loop bandwidth (rad/s).
        current_bandwidth: f64,
    },
    /// A stiff speed loop: pole placement at `natural_frequency_hz` and `damping_ratio` on the
    /// drive's output inertia plus the top element's (a stiff drive holds the surface speed, so
    /// stick-slip shows downhole, not at the motor).
    Stiff {
        /// Closed-loop natural frequency (Hz), > 0.
        natural_frequency_hz: f64,
        /// Closed-loop damping ratio (–), > 0.
        damping_ratio: f64,
        /// Inner current-loop bandwidth (rad/s).
        current_bandwidth: f64,
    },
    /// A soft ("SoftTorque") loop: k_p = 4 Z_t of the first pipe element below the top,
    /// k_i = (2π f₀)² J_drive (see [`SpeedController::soft_torque`]); the torsional waves are
    /// absorbed at the top, and the surface speed swings with the string.
    Soft {
        /// Tuning frequency f₀ (Hz), > 0.
        tuning_frequency_hz: f64,
        /// Inner current-loop bandwidth (rad/s).
        current_bandwidth: f64,
    },
}

/// The nominal velocity-weakening friction law at the bit or brake (`StribeckBit`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BitRockSpec {
    /// Static (breakaway) friction coefficient μ_s (–).
    pub mu_static: f64,
    /// Kinetic friction coefficient μ_c ≤ μ_s (–).
    pub mu_kinetic: f64,
    /// Stribeck decay speed ω_s (rad/s), > 0.
    pub stribeck_speed_rad_s: f64,
    /// Effective friction radius (m); default ⅔ of the bit element's outer radius.
    #[serde(default)]
    pub radius_m: Option<f64>,
    /// Relative bit-torque ripple a of T (1 + a sin nφ) (–), in [0, 1); default 0.
    #[serde(default)]
    pub torque_ripple: f64,
    /// Ripple lobes per revolution n; default 2.
    #[serde(default = "two")]
    pub torque_lobes: u32,
}

fn two() -> u32 {
    2
}

/// The nominal operating point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingPoint {
    /// Rotary speed setpoint (rpm), > 0.
    pub rpm: f64,
    /// Weight on bit or brake normal force setpoint (N), ≥ 0.
    pub wob_n: f64,
    /// Wall friction coefficient (–), ≥ 0; default 0.2.
    #[serde(default = "wall_friction")]
    pub wall_friction: f64,
    /// Fluid density (kg/m³), > 0; default 1.2 (air).
    #[serde(default = "air_density")]
    pub fluid_density_kg_m3: f64,
    /// Fluid viscosity (Pa·s), ≥ 0; default 1.8e-5 (air).
    #[serde(default = "air_viscosity")]
    pub fluid_viscosity_pa_s: f64,
}

fn wall_friction() -> f64 {
    0.2
}
fn air_density() -> f64 {
    1.2
}
fn air_viscosity() -> f64 {
    1.8e-5
}

/// The sensors: what the rig records, in which units its logger writes it, at which rate, with
/// which noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSpec {
    /// Sample rate of the surface channels (Hz); default 1000.
    pub sample_rate_hz: f64,
    /// Seeded additive noise per channel, in SI (the format of `[stages.simulate.sensor_noise]`).
    pub noise: ChannelNoise,
    /// The channels the rig records, as mapping files name them (`rotary_speed`,
    /// `surface_torque`, `bit_speed`, ...); default the five surface channels. The twin
    /// simulates every channel; `export_mcap` with `rig` writes these.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channels: Option<Vec<String>>,
    /// Units the rig's logger writes channels in (channel → a named unit of the mapping files,
    /// e.g. `rotary_speed = "rpm"`); default SI. The rig's mapping file must say the same.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub units: BTreeMap<String, String>,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self { sample_rate_hz: 1000.0, noise: ChannelNoise::default(), channels: None, units: BTreeMap::new() }
    }
}

impl RigSpec {
    /// The channels the rig records and their units (`[sensors] channels`, `[sensors.units]`),
    /// checked; errors name the key.
    pub fn recorded_channels(&self) -> Result<ChannelSelection> {
        ChannelSelection::parse(self.sensors.channels.as_deref(), &self.sensors.units)
            .map_err(|(key, e)| invalid(&format!("sensors.{key}"), f64::NAN, &e))
    }

    /// Checks every part, naming the key: the string builds, the drive's and the friction law's
    /// parameters are in range, the operating point is physical.
    pub fn check(&self) -> Result<()> {
        self.recorded_channels()?;
        let string = self.string.build().map_err(|e| invalid("string", f64::NAN, &e.to_string()))?;
        if string.n_segments() < 2 {
            return Err(invalid(
                "string.elements",
                string.n_segments() as f64,
                "needs at least a top and a bit element",
            ));
        }
        self.top_drive()?.check()?;
        let b = &self.bit_rock;
        require_non_negative("bit_rock.mu_static", b.mu_static)?;
        require_non_negative("bit_rock.mu_kinetic", b.mu_kinetic)?;
        if b.mu_kinetic > b.mu_static {
            return Err(invalid(
                "bit_rock.mu_kinetic",
                b.mu_kinetic,
                &format!("must not exceed mu_static = {}", b.mu_static),
            ));
        }
        require_positive("bit_rock.stribeck_speed_rad_s", b.stribeck_speed_rad_s)?;
        if let Some(r) = b.radius_m {
            require_positive("bit_rock.radius_m", r)?;
        }
        if !(0.0..1.0).contains(&b.torque_ripple) {
            return Err(invalid("bit_rock.torque_ripple", b.torque_ripple, "must lie in [0, 1)"));
        }
        let o = &self.operating;
        require_positive("operating.rpm", o.rpm)?;
        require_non_negative("operating.wob_n", o.wob_n)?;
        require_non_negative("operating.wall_friction", o.wall_friction)?;
        require_positive("operating.fluid_density_kg_m3", o.fluid_density_kg_m3)?;
        require_non_negative("operating.fluid_viscosity_pa_s", o.fluid_viscosity_pa_s)?;
        require_positive("sensors.sample_rate_hz", self.sensors.sample_rate_hz)?;
        Ok(())
    }

    /// The drive's parameters with the controller gains resolved from the preset.
    pub fn top_drive(&self) -> Result<TopDriveParams> {
        let d = &self.drive;
        require_non_negative("drive.gearbox_inertia", d.gearbox_inertia)?;
        let base = TopDriveParams {
            motor: d.motor,
            controller: SpeedController { kp: 0.0, ki: 0.0, current_bandwidth: 1.0 },
            gearbox_inertia: d.gearbox_inertia,
        };
        let controller = match d.controller {
            ControllerSpec::Gains { kp, ki, current_bandwidth } => SpeedController { kp, ki, current_bandwidth },
            ControllerSpec::Stiff { natural_frequency_hz, damping_ratio, current_bandwidth } => {
                require_positive("drive.controller.natural_frequency_hz", natural_frequency_hz)?;
                require_positive("drive.controller.damping_ratio", damping_ratio)?;
                let inertia = base.output_inertia() + self.top_element_inertia()?;
                SpeedController::pole_placement(inertia, TAU * natural_frequency_hz, damping_ratio, current_bandwidth)
            }
            ControllerSpec::Soft { tuning_frequency_hz, current_bandwidth } => {
                require_positive("drive.controller.tuning_frequency_hz", tuning_frequency_hz)?;
                let inertia = base.output_inertia() + self.top_element_inertia()?;
                SpeedController::soft_torque(inertia, self.pipe_impedance()?, tuning_frequency_hz, current_bandwidth)
            }
        };
        let params = TopDriveParams { controller, ..base };
        params.check()?;
        Ok(params)
    }

    fn top_element_inertia(&self) -> Result<f64> {
        let s = self.string.build().map_err(|e| invalid("string", f64::NAN, &e.to_string()))?;
        Ok(s.segments()[0].polar_inertia)
    }

    /// Torsional impedance Z_t = J_p √(G ρ) of the first element below the top (N·m·s/rad).
    fn pipe_impedance(&self) -> Result<f64> {
        let el =
            self.string.elements.get(1).ok_or_else(|| invalid("string.elements", 1.0, "needs a second element"))?;
        let m = self.string.materials.get(&el.material).ok_or_else(|| {
            invalid("string.elements.1.material", f64::NAN, &format!("unknown material `{}`", el.material))
        })?;
        let jp = std::f64::consts::PI / 32.0 * (el.outer_diameter.powi(4) - el.inner_diameter.powi(4));
        Ok(torsional_impedance(jp, m.shear_modulus, m.density))
    }

    /// The twin run of this rig at its nominal operating point: one [`ScenarioSample`] (no
    /// imbalance, cam or formation; `label` as the intended label), seeded by `seed`.
    pub fn sample(&self, label: Label, seed: u64) -> ScenarioSample {
        let b = &self.bit_rock;
        let o = &self.operating;
        ScenarioSample {
            scenario: self.name.clone(),
            rig: self.kind,
            intended_label: label,
            base_seed: seed,
            run_index: 0,
            rpm: o.rpm,
            wob_n: o.wob_n,
            mu_static: b.mu_static,
            mu_kinetic: b.mu_kinetic,
            stribeck_speed_rad_s: b.stribeck_speed_rad_s,
            imbalance_kg_m: 0.0,
            mud_density_kg_m3: o.fluid_density_kg_m3,
            mud_viscosity_pa_s: o.fluid_viscosity_pa_s,
            formation_amplitude_m: 0.0,
            formation_lobes: 0,
            cam_lift_m: 0.0,
            wall_friction: o.wall_friction,
            run_seed: seed,
            bit_torque_ripple: b.torque_ripple,
            bit_torque_lobes: b.torque_lobes,
        }
    }

    /// Options of a run of this rig: its sensors and drive, `duration_s` recorded after `warmup_s`.
    pub fn run_options(&self, duration_s: f64, warmup_s: f64) -> Result<RunOptions> {
        let timing = RunTiming { duration_s, warmup_s, sample_rate_hz: self.sensors.sample_rate_hz };
        timing.check()?;
        let settings = TwinSettings {
            top_drive: Some(self.top_drive()?),
            bit_radius: self.bit_rock.radius_m,
            start_from_rest: true,
            ..TwinSettings::default()
        };
        Ok(RunOptions {
            timing,
            max_energy_j: None,
            sensor_noise: self.sensors.noise,
            settings,
            metric_settings: MetricSettings::default(),
            label_thresholds: LabelThresholds::default(),
        })
    }
}

fn invalid(name: &str, value: f64, reason: &str) -> ScenarioError {
    ScenarioError::InvalidParameter { name: name.into(), value, reason: reason.into() }
}
