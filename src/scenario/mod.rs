//! Scenario layer: everything around the mechanics that defines *what* is simulated and *how it is
//! observed*.
//!
//! - [`TopDrive`]: DC motor + cascaded PI speed controller; input the top-element speed, output the
//!   torque on the string and the motor-current channel.
//! - [`Hoist`]: WOB control by hook load (field) or by a spring-mounted platform (lab rig).
//! - [`StribeckBit`]: the velocity-weakening bit torque law that produces stick-slip;
//!   [`single_dof_stick_slip`]: the closed-form single-DOF limit cycle (period, SSI, torque swing).
//! - [`CamProfile`], [`FormationExcitation`], [`imbalance_force`]: axial and lateral excitations.
//! - [`SeverityMetrics`], [`measure_label`], [`Label`]: downhole truth → severity → label.
//! - [`ScenarioSpec`], [`ScenarioSet`], [`ScenarioSample`]: TOML parameter regions and seeded sampling.
//! - [`SensorConfig`], [`synthesize_surface`]: model outputs → sampled, noisy surface channels.
//!
//! Everything is pure (no I/O, no printing, no global RNG): randomness comes from ChaCha8 seeded
//! explicitly, so a run is a function of its scenario, base seed and run index.
//!
//! # Example: label a window of downhole truth
//!
//! ```
//! use drilltwin::scenario::{
//!     DownholeWindow, Label, LabelThresholds, MetricSettings, SeverityMetrics, Severity, measure_label,
//! };
//! # fn main() -> Result<(), drilltwin::scenario::ScenarioError> {
//! let n = 1000;
//! let dt = 1e-3;
//! // Bit speed swinging ±10.5 rad/s around 10 rad/s: SSI ≈ 1.05 ≥ 1 (full sticking).
//! let speed: Vec<f64> = (0..n).map(|i| 10.0 + 10.5 * (i as f64 * 0.0628318).sin()).collect();
//! let wob = vec![500.0; n];
//! let zeros = vec![0.0; n];
//! let contact = vec![false; n];
//! let window = DownholeWindow { dt, bit_speed: &speed, wob: &wob, lateral_x: &zeros, lateral_y: &zeros, contact: &contact, clearance: 0.01, lateral_shock: None };
//! let metrics = SeverityMetrics::from_window(&window, &MetricSettings::default())?;
//! let label = measure_label(&metrics, &LabelThresholds::default());
//! assert_eq!(label, Label::StickSlip(Severity::High));
//! assert_eq!(label.to_string(), "stick_slip_high");
//! assert_eq!("stick_slip_high".parse::<Label>()?, label);
//! # Ok(()) }
//! ```
//!
//! # Wiring into the mechanics (`physics::ExternalLoads`)
//!
//! The mechanics calls `apply(t, state, forces)` once per step and `accept(state)` after it. A
//! top-drive + bit adapter (to live beside the mechanics, since it needs its types) would:
//!
//! ```text
//! apply:  forces.add_torque(0, top_drive.torque(&top_drive.state));              // segment 0 = top
//!         let w = wob from the bit interface / contact;  let wb = state.segment(last).spin_rate();
//!         forces.add_torque(last, -bit_law.torque(wb, state.vel(last, DOF_Z), w));
//!         forces.add_force(last, [0, 0, -profile.contact_force(φ_b, wb, z_b_up, vz_b_up, k, c)]); // up = −z
//!         forces.add_force(0, [0, 0, hoist.top_force(state.pos(0, DOF_Z))]);
//! accept: top_drive.step(state.t - t_prev, state.segment(0).spin_rate()); hoist.step(dt);
//! ```
//!
//! and add [`TopDriveParams::output_inertia`] to the top segment's polar inertia.

mod bit_rock;
mod error;
mod excitation;
mod hoist;
mod label;
mod metrics;
mod rig;
mod run;
mod sensors;
mod spec;
mod stick_slip;
mod top_drive;
mod twin;

pub use bit_rock::StribeckBit;
pub use error::{Result, ScenarioError};
pub use excitation::{BottomProfile, CamProfile, FormationExcitation, imbalance_force};
pub use hoist::{Hoist, HoistMode, HoistState, buoyed_weight, platform_wob, wob_from_hook_load};
pub use label::{Bands, Label, LabelComparison, LabelThresholds, Phenomenon, Severity, compare_labels, measure_label};
pub use metrics::{
    DownholeWindow, MetricSettings, Precession, SeverityMetrics, WhirlDirection, contact_fraction, contacts_per_second,
    lateral_shock_rms, lift_off_fraction, precession, stick_slip_index, sticking_fraction, wob_cv, wob_fluctuation,
};
pub use rig::{BitRockSpec, ControllerSpec, DriveSpec, OperatingPoint, RigSpec, SensorSpec};
pub use run::{
    DEFAULT_SAMPLE_RATE_HZ, DEFAULT_WARMUP_S, Downhole, MAX_SAMPLE_RATE_HZ, OVERSAMPLE, RunData, RunOptions, RunTiming,
    simulate_run,
};
pub use sensors::{
    ChannelNoise, NoiseModel, SensorConfig, SurfaceChannels, SurfaceTruth, differentiate, encoder_speed, low_pass,
    quantise_angle, resample_linear, sample_times, synthesize_surface,
};
pub use spec::{CountRange, ParamRange, Rig, ScenarioSample, ScenarioSet, ScenarioSpec};
pub use stick_slip::{StickSlipCycle, single_dof_stick_slip};
pub use top_drive::{
    DcMotor, SpeedController, TopDrive, TopDriveParams, TopDriveRates, TopDriveState, torsional_impedance,
};
pub use twin::{Bottom, Twin, TwinError, TwinLoads, TwinRecord, TwinSettings, named_interface};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn autotraits() {
        fn check<T: Send + Sync + Unpin + Clone + std::fmt::Debug>() {}
        check::<TopDrive>();
        check::<Hoist>();
        check::<StribeckBit>();
        check::<CamProfile>();
        check::<FormationExcitation>();
        check::<Label>();
        check::<LabelThresholds>();
        check::<SeverityMetrics>();
        check::<ScenarioSpec>();
        check::<ScenarioSet>();
        check::<ScenarioSample>();
        check::<SensorConfig>();
        check::<SurfaceChannels>();
    }
}
