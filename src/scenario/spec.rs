//! Scenario definitions: TOML-facing parameter regions, their checks, and seeded per-run sampling.
//!
//! A scenario is a box in parameter space plus the label it is meant to produce. Each run draws its
//! parameters uniformly from the box with a ChaCha8 generator seeded by (base seed ⊕ hash of the
//! scenario name) and with the **run index as the ChaCha stream**, so run *i* of a scenario gets the same
//! parameters whatever the thread count or the order runs are executed in.
//!
//! ```toml
//! [[scenario]]
//! name = "lab_stick_slip_high"
//! rig = "lab_rig"
//! intended_label = "stick_slip_high"
//! rpm = { min = 60.0, max = 70.0 }
//! wob_n = { min = 500.0, max = 600.0 }
//! # … every range key is required; see ScenarioSpec
//! ```

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::bit_rock::StribeckBit;
use super::error::{Result, ScenarioError, require_non_negative};
use super::excitation::{CamProfile, FormationExcitation};
use super::label::{Label, LabelComparison, compare_labels};

/// A closed interval [min, max] of a real parameter (units those of the key).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamRange {
    /// Lower bound (inclusive).
    pub min: f64,
    /// Upper bound (inclusive).
    pub max: f64,
}

/// What a range's values must satisfy.
#[derive(Debug, Clone, Copy)]
enum Bound {
    Positive,
    NonNegative,
}

impl ParamRange {
    /// A degenerate range holding one value.
    pub fn fixed(value: f64) -> Self {
        Self { min: value, max: value }
    }

    fn check(&self, key: &str, bound: Bound) -> Result<()> {
        for (which, v) in [("min", self.min), ("max", self.max)] {
            let ok = v.is_finite()
                && match bound {
                    Bound::Positive => v > 0.0,
                    Bound::NonNegative => v >= 0.0,
                };
            if !ok {
                let reason = match bound {
                    Bound::Positive => "must be finite and > 0",
                    Bound::NonNegative => "must be finite and >= 0",
                };
                return Err(ScenarioError::InvalidParameter {
                    name: format!("{key}.{which}"),
                    value: v,
                    reason: reason.to_string(),
                });
            }
        }
        if self.min > self.max {
            return Err(ScenarioError::InvertedRange { name: key.to_string(), min: self.min, max: self.max });
        }
        Ok(())
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        if self.min == self.max { self.min } else { rng.random_range(self.min..=self.max) }
    }
}

/// A closed interval of an integer parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountRange {
    /// Lower bound (inclusive).
    pub min: u32,
    /// Upper bound (inclusive).
    pub max: u32,
}

impl CountRange {
    fn check(&self, key: &str) -> Result<()> {
        if self.min > self.max {
            return Err(ScenarioError::InvertedRange {
                name: key.to_string(),
                min: self.min as f64,
                max: self.max as f64,
            });
        }
        Ok(())
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> u32 {
        if self.min == self.max { self.min } else { rng.random_range(self.min..=self.max) }
    }
}

/// Which twin a scenario runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rig {
    /// The thesis's laboratory apparatus (§6.4).
    LabRig,
    /// A field vertical string (§5.4).
    FieldString,
}

/// One scenario: a parameter region and the label it should produce.
///
/// Every range key is required so a TOML file states the whole region explicitly; unknown keys are
/// rejected. Ranges are inclusive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Unique name within its set (used in run ids and to decorrelate seeds).
    pub name: String,
    /// Which twin.
    pub rig: Rig,
    /// Label the scenario is designed to produce (compared with the measured one after the run).
    pub intended_label: Label,
    /// Free-text description: how the condition is produced (optional).
    #[serde(default)]
    pub description: String,
    /// Rotary speed setpoint (rpm), > 0.
    pub rpm: ParamRange,
    /// Weight on bit (N), ≥ 0.
    pub wob_n: ParamRange,
    /// Bit static friction coefficient μ_s (–), ≥ 0.
    pub mu_static: ParamRange,
    /// Bit kinetic friction coefficient μ_c (–), ≥ 0 and `mu_kinetic.max ≤ mu_static.min`.
    pub mu_kinetic: ParamRange,
    /// Stribeck decay speed ω_s of the bit law (rad/s), > 0.
    pub stribeck_speed_rad_s: ParamRange,
    /// Mass imbalance m_u·e (kg·m), ≥ 0.
    pub imbalance_kg_m: ParamRange,
    /// Drilling fluid density (kg/m³), > 0 (air ≈ 1.2 on the lab rig).
    pub mud_density_kg_m3: ParamRange,
    /// Drilling fluid (plastic) viscosity (Pa·s), ≥ 0.
    pub mud_viscosity_pa_s: ParamRange,
    /// Amplitude of the formation-induced bottom profile (m), ≥ 0 (field strings; 0 on the lab rig).
    pub formation_amplitude_m: ParamRange,
    /// Lobes of the formation profile per revolution (–).
    pub formation_lobes: CountRange,
    /// Lab cam lift height (m), ≥ 0 (0 = cam disengaged, and always 0 on field strings).
    pub cam_lift_m: ParamRange,
    /// Wall (string–borehole) friction coefficient (–), ≥ 0; high values model the lab rig's rubber
    /// skins that provoke backward whirl.
    pub wall_friction: ParamRange,
    /// Relative amplitude a of the bit-torque ripple T_b (1 + a sin(n φ)) (–), 0 ≤ a < 1; default 0 (none).
    /// Forces torsional oscillation without sticking: the low and medium stick-slip conditions.
    #[serde(default = "no_ripple")]
    pub bit_torque_ripple: ParamRange,
    /// Ripple fluctuations per bit revolution n (–); default 2 (the lab cam's two flanks).
    #[serde(default = "two_lobes")]
    pub bit_torque_lobes: CountRange,
}

fn no_ripple() -> ParamRange {
    ParamRange::fixed(0.0)
}

fn two_lobes() -> CountRange {
    CountRange { min: 2, max: 2 }
}

/// One run's parameters, drawn from a [`ScenarioSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioSample {
    /// Scenario name.
    pub scenario: String,
    /// Which twin.
    pub rig: Rig,
    /// Intended label.
    pub intended_label: Label,
    /// Base seed of the sweep.
    pub base_seed: u64,
    /// Run index within the scenario (the ChaCha stream).
    pub run_index: u64,
    /// Rotary speed setpoint (rpm).
    pub rpm: f64,
    /// Weight on bit (N).
    pub wob_n: f64,
    /// Static friction coefficient (–).
    pub mu_static: f64,
    /// Kinetic friction coefficient (–).
    pub mu_kinetic: f64,
    /// Stribeck speed (rad/s).
    pub stribeck_speed_rad_s: f64,
    /// Mass imbalance m_u·e (kg·m).
    pub imbalance_kg_m: f64,
    /// Mud density (kg/m³).
    pub mud_density_kg_m3: f64,
    /// Mud viscosity (Pa·s).
    pub mud_viscosity_pa_s: f64,
    /// Formation profile amplitude (m).
    pub formation_amplitude_m: f64,
    /// Formation profile lobes (–).
    pub formation_lobes: u32,
    /// Cam lift (m).
    pub cam_lift_m: f64,
    /// Wall friction coefficient (–).
    pub wall_friction: f64,
    /// Seed for this run's own random processes (formation roughness, sensor noise).
    pub run_seed: u64,
    /// Bit-torque ripple amplitude (–).
    pub bit_torque_ripple: f64,
    /// Bit-torque ripple lobes per revolution (–).
    pub bit_torque_lobes: u32,
}

impl ScenarioSample {
    /// Rotary speed setpoint in rad/s.
    pub fn rpm_rad_s(&self) -> f64 {
        self.rpm * std::f64::consts::TAU / 60.0
    }

    /// The velocity-weakening bit law of this run, for effective bit radius `bit_radius` (m) and
    /// regularisation speed `regularisation_speed` (rad/s; keep ≪ the Stribeck speed, see
    /// [`StribeckBit`] for the explicit-step limit it implies).
    pub fn stribeck_bit(&self, bit_radius: f64, regularisation_speed: f64) -> Result<StribeckBit> {
        let b = StribeckBit {
            bit_radius,
            mu_static: self.mu_static,
            mu_kinetic: self.mu_kinetic,
            stribeck_speed: self.stribeck_speed_rad_s,
            regularisation_speed,
        };
        b.check()?;
        Ok(b)
    }

    /// The lab cam profile of this run ([`CamProfile::lab_rig`] lobes and drop, this run's lift), or
    /// `None` when the cam is disengaged (lift 0).
    pub fn cam_profile(&self) -> Option<CamProfile> {
        (self.cam_lift_m > 0.0).then(|| CamProfile { lift: self.cam_lift_m, ..CamProfile::lab_rig() })
    }

    /// The formation profile of this run, or `None` when its amplitude is 0. Roughness RMS is
    /// `roughness_fraction` (–) of the lobe amplitude, 16 modes up to 20 rad⁻¹, seeded by `run_seed`.
    pub fn formation(&self, roughness_fraction: f64) -> Result<Option<FormationExcitation>> {
        if self.formation_amplitude_m <= 0.0 {
            return Ok(None);
        }
        require_non_negative("roughness_fraction", roughness_fraction)?;
        FormationExcitation::new(
            self.formation_lobes,
            self.formation_amplitude_m,
            roughness_fraction * self.formation_amplitude_m,
            16,
            20.0,
            self.run_seed,
        )
        .map(Some)
    }

    /// Compare this run's intended label with the `measured` one.
    pub fn compare(&self, measured: Label) -> LabelComparison {
        compare_labels(self.intended_label, measured)
    }
}

/// 64-bit FNV-1a: a fixed, platform-independent string hash (std's hasher may change between releases).
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

impl ScenarioSpec {
    /// Validate every range, naming the offending key (`rpm.min`, `wob_n`, …).
    ///
    /// Rules: finite bounds, min ≤ max; rpm, Stribeck speed and mud density > 0; everything else ≥ 0;
    /// `mu_kinetic.max ≤ mu_static.min` so every draw has μ_c ≤ μ_s; a non-empty name.
    pub fn check(&self) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(ScenarioError::InvalidParameter {
                name: "name".into(),
                value: f64::NAN,
                reason: "must be a non-empty string".into(),
            });
        }
        use Bound::*;
        self.rpm.check("rpm", Positive)?;
        self.wob_n.check("wob_n", NonNegative)?;
        self.mu_static.check("mu_static", NonNegative)?;
        self.mu_kinetic.check("mu_kinetic", NonNegative)?;
        if self.mu_kinetic.max > self.mu_static.min {
            return Err(ScenarioError::InvalidParameter {
                name: "mu_kinetic.max".into(),
                value: self.mu_kinetic.max,
                reason: format!(
                    "must not exceed mu_static.min = {} (kinetic friction above static would reverse the Stribeck effect)",
                    self.mu_static.min
                ),
            });
        }
        self.stribeck_speed_rad_s.check("stribeck_speed_rad_s", Positive)?;
        self.imbalance_kg_m.check("imbalance_kg_m", NonNegative)?;
        self.mud_density_kg_m3.check("mud_density_kg_m3", Positive)?;
        self.mud_viscosity_pa_s.check("mud_viscosity_pa_s", NonNegative)?;
        self.formation_amplitude_m.check("formation_amplitude_m", NonNegative)?;
        self.formation_lobes.check("formation_lobes")?;
        self.cam_lift_m.check("cam_lift_m", NonNegative)?;
        self.wall_friction.check("wall_friction", NonNegative)?;
        self.bit_torque_ripple.check("bit_torque_ripple", NonNegative)?;
        if self.bit_torque_ripple.max >= 1.0 {
            return Err(ScenarioError::InvalidParameter {
                name: "bit_torque_ripple.max".into(),
                value: self.bit_torque_ripple.max,
                reason: "must be < 1 (the bit torque would reverse)".into(),
            });
        }
        self.bit_torque_lobes.check("bit_torque_lobes")?;
        Ok(())
    }

    /// Draw run `run_index`'s parameters (checked first). Deterministic in (`base_seed`, name,
    /// `run_index`); parameters are drawn in the field order of [`ScenarioSample`], so adding a new key
    /// at the end keeps earlier draws unchanged.
    pub fn sample(&self, base_seed: u64, run_index: u64) -> Result<ScenarioSample> {
        self.check()?;
        let mut rng = ChaCha8Rng::seed_from_u64(base_seed ^ fnv1a(&self.name));
        rng.set_stream(run_index);
        Ok(ScenarioSample {
            scenario: self.name.clone(),
            rig: self.rig,
            intended_label: self.intended_label,
            base_seed,
            run_index,
            rpm: self.rpm.draw(&mut rng),
            wob_n: self.wob_n.draw(&mut rng),
            mu_static: self.mu_static.draw(&mut rng),
            mu_kinetic: self.mu_kinetic.draw(&mut rng),
            stribeck_speed_rad_s: self.stribeck_speed_rad_s.draw(&mut rng),
            imbalance_kg_m: self.imbalance_kg_m.draw(&mut rng),
            mud_density_kg_m3: self.mud_density_kg_m3.draw(&mut rng),
            mud_viscosity_pa_s: self.mud_viscosity_pa_s.draw(&mut rng),
            formation_amplitude_m: self.formation_amplitude_m.draw(&mut rng),
            formation_lobes: self.formation_lobes.draw(&mut rng),
            cam_lift_m: self.cam_lift_m.draw(&mut rng),
            wall_friction: self.wall_friction.draw(&mut rng),
            run_seed: rng.random(),
            bit_torque_ripple: self.bit_torque_ripple.draw(&mut rng),
            bit_torque_lobes: self.bit_torque_lobes.draw(&mut rng),
        })
    }
}

/// A set of scenarios, as stored in `datasets/scenarios/*.toml` (`[[scenario]]` tables).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSet {
    /// The scenarios.
    #[serde(rename = "scenario")]
    pub scenarios: Vec<ScenarioSpec>,
}

impl ScenarioSet {
    /// Check every scenario (errors say which one) and that names are unique.
    pub fn check(&self) -> Result<()> {
        let mut seen = std::collections::HashSet::new();
        for s in &self.scenarios {
            s.check().map_err(|e| ScenarioError::InScenario { scenario: s.name.clone(), source: Box::new(e) })?;
            if !seen.insert(s.name.as_str()) {
                return Err(ScenarioError::DuplicateScenario(s.name.clone()));
            }
        }
        Ok(())
    }

    /// Runs `0..runs_per_scenario` of every scenario, scenario-major order.
    pub fn sample_all(&self, base_seed: u64, runs_per_scenario: u64) -> Result<Vec<ScenarioSample>> {
        self.check()?;
        let mut out = Vec::with_capacity(self.scenarios.len() * runs_per_scenario as usize);
        for s in &self.scenarios {
            for i in 0..runs_per_scenario {
                out.push(s.sample(base_seed, i)?);
            }
        }
        Ok(out)
    }

    /// The scenario named `name`, if any.
    pub fn get(&self, name: &str) -> Option<&ScenarioSpec> {
        self.scenarios.iter().find(|s| s.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Severity;
    use proptest::prelude::*;

    const LAB: &str = include_str!("../../datasets/scenarios/lab_rig.toml");
    const FIELD: &str = include_str!("../../datasets/scenarios/field_string.toml");

    fn spec() -> ScenarioSpec {
        ScenarioSpec {
            name: "t".into(),
            rig: Rig::LabRig,
            intended_label: Label::StickSlip(Severity::High),
            description: String::new(),
            rpm: ParamRange { min: 60.0, max: 70.0 },
            wob_n: ParamRange { min: 500.0, max: 600.0 },
            mu_static: ParamRange { min: 0.8, max: 0.9 },
            mu_kinetic: ParamRange { min: 0.3, max: 0.35 },
            stribeck_speed_rad_s: ParamRange { min: 0.5, max: 1.5 },
            imbalance_kg_m: ParamRange::fixed(0.0),
            mud_density_kg_m3: ParamRange::fixed(1.2),
            mud_viscosity_pa_s: ParamRange::fixed(1.8e-5),
            formation_amplitude_m: ParamRange::fixed(0.0),
            formation_lobes: CountRange { min: 0, max: 0 },
            cam_lift_m: ParamRange::fixed(0.0),
            wall_friction: ParamRange { min: 0.1, max: 0.2 },
            bit_torque_ripple: no_ripple(),
            bit_torque_lobes: two_lobes(),
        }
    }

    fn check_set(text: &str, rig: Rig) {
        let set: ScenarioSet = toml::from_str(text).unwrap();
        set.check().unwrap();
        assert_eq!(set.scenarios.len(), 10);
        let mut labels: Vec<Label> = set.scenarios.iter().map(|s| s.intended_label).collect();
        for l in Label::ALL {
            assert_eq!(labels.iter().filter(|x| **x == l).count(), 1, "label {l} must appear once");
        }
        labels.dedup();
        for s in &set.scenarios {
            assert_eq!(s.rig, rig);
            assert!(s.name.ends_with(s.intended_label.as_str()), "{} vs {}", s.name, s.intended_label);
            assert!(!s.description.is_empty());
        }
        let runs = set.sample_all(42, 3).unwrap();
        assert_eq!(runs.len(), 30);
    }

    #[test]
    fn builtin_sets_parse_and_validate() {
        check_set(LAB, Rig::LabRig);
        check_set(FIELD, Rig::FieldString);
    }

    /// Within each phenomenon, the driver the thesis names grows with severity (ranges compared by
    /// midpoint): friction contrast μ_s − μ_c and 1/rpm for stick-slip, cam lift / formation amplitude
    /// for bit bounce, imbalance for forward whirl (low → medium) and wall friction for backward
    /// whirl (medium → high).
    #[test]
    fn builtin_severity_drivers_are_ordered() {
        let mid = |r: ParamRange| 0.5 * (r.min + r.max);
        for text in [LAB, FIELD] {
            let set: ScenarioSet = toml::from_str(text).unwrap();
            let by = |l: Label| set.scenarios.iter().find(|s| s.intended_label == l).unwrap();
            let sev = Severity::ALL;
            for w in sev.windows(2) {
                let (a, b) = (by(Label::StickSlip(w[0])), by(Label::StickSlip(w[1])));
                // Torsional drive: a stronger bit-torque ripple (forced oscillation) or a larger
                // static/kinetic contrast (velocity-weakening instability), at the same or lower speed.
                let contrast = |s: &ScenarioSpec| mid(s.mu_static) - mid(s.mu_kinetic);
                assert!(
                    mid(b.bit_torque_ripple) > mid(a.bit_torque_ripple) || contrast(b) > contrast(a),
                    "{} vs {}",
                    a.name,
                    b.name
                );
                assert!(mid(b.rpm) <= mid(a.rpm));
                let (a, b) = (by(Label::BitBounce(w[0])), by(Label::BitBounce(w[1])));
                assert!(
                    mid(b.cam_lift_m) + mid(b.formation_amplitude_m) > mid(a.cam_lift_m) + mid(a.formation_amplitude_m)
                );
                let (a, b) = (by(Label::Whirl(w[0])), by(Label::Whirl(w[1])));
                // The high level is driven by the wall friction: on the lab rig it rolls the collar
                // backwards (the rubber skins), on the field string it makes the heavily eccentric
                // collar hammer the wall; below it, the imbalance grades forward whirl
                // (docs/stages/simulate.md).
                if w[1] == Severity::High {
                    assert!(mid(b.wall_friction) > mid(a.wall_friction), "{} vs {}", a.name, b.name);
                } else {
                    assert!(mid(b.imbalance_kg_m) > mid(a.imbalance_kg_m), "{} vs {}", a.name, b.name);
                }
            }
        }
    }

    #[test]
    fn unknown_keys_rejected() {
        let text = LAB.replacen("wall_friction", "wall_fricton", 1);
        assert!(toml::from_str::<ScenarioSet>(&text).is_err());
        let text = LAB.replacen("rpm = { min", "rpm = { mean = 1.0, min", 1);
        assert!(toml::from_str::<ScenarioSet>(&text).is_err());
    }

    #[test]
    fn invalid_ranges_name_the_key() {
        let mut s = spec();
        s.rpm.min = 0.0;
        assert!(s.check().unwrap_err().to_string().contains("rpm.min"));
        let mut s = spec();
        s.wob_n.min = -1.0;
        assert!(s.check().unwrap_err().to_string().contains("wob_n.min"));
        let mut s = spec();
        s.stribeck_speed_rad_s = ParamRange { min: 2.0, max: 1.0 };
        let e = s.check().unwrap_err();
        assert!(matches!(e, ScenarioError::InvertedRange { .. }));
        assert!(e.to_string().contains("stribeck_speed_rad_s"));
        let mut s = spec();
        s.mu_kinetic.max = 0.85;
        assert!(s.check().unwrap_err().to_string().contains("mu_kinetic.max"));
        let mut s = spec();
        s.formation_lobes = CountRange { min: 4, max: 3 };
        assert!(s.check().unwrap_err().to_string().contains("formation_lobes"));
        let mut s = spec();
        s.mud_density_kg_m3.max = f64::INFINITY;
        assert!(s.check().unwrap_err().to_string().contains("mud_density_kg_m3.max"));
        assert!(s.sample(1, 0).is_err());
        let set = ScenarioSet { scenarios: vec![spec(), s] };
        let e = set.check().unwrap_err().to_string();
        assert!(e.contains("scenario `t`") && e.contains("mud_density_kg_m3"));
        let set = ScenarioSet { scenarios: vec![spec(), spec()] };
        assert!(matches!(set.check(), Err(ScenarioError::DuplicateScenario(_))));
    }

    #[test]
    fn sampling_is_deterministic_and_run_independent() {
        let s = spec();
        let a = s.sample(7, 3).unwrap();
        assert_eq!(a, s.sample(7, 3).unwrap());
        assert_ne!(a.rpm, s.sample(7, 4).unwrap().rpm);
        assert_ne!(a.rpm, s.sample(8, 3).unwrap().rpm);
        // Order-independence: drawing run 3 after runs 0..3 gives the same as drawing it alone.
        let all: Vec<_> = (0..5).map(|i| s.sample(7, i).unwrap()).collect();
        assert_eq!(all[3], a);
        // Different scenario names decorrelate the draws.
        let other = ScenarioSpec { name: "u".into(), ..spec() };
        assert_ne!(other.sample(7, 3).unwrap().rpm, a.rpm);
        assert!((a.rpm_rad_s() - a.rpm * std::f64::consts::PI / 30.0).abs() < 1e-12);
    }

    #[test]
    fn sample_builds_runtime_models() {
        let set: ScenarioSet = toml::from_str(FIELD).unwrap();
        let bb = set.get("field_bit_bounce_high").unwrap().sample(5, 0).unwrap();
        let f = bb.formation(0.2).unwrap().unwrap();
        assert_eq!(f.lobes(), 3);
        assert!(bb.cam_profile().is_none());
        let b = bb.stribeck_bit(0.1, 1e-3).unwrap();
        assert!(b.mu_kinetic <= b.mu_static);
        let lab: ScenarioSet = toml::from_str(LAB).unwrap();
        let cam = lab.get("lab_bit_bounce_medium").unwrap().sample(5, 0).unwrap();
        assert!(cam.cam_profile().unwrap().lift >= 0.8e-3);
        assert!(cam.formation(0.2).unwrap().is_none());
        assert!(cam.compare(Label::Normal).is_disagreement());
        assert!(cam.stribeck_bit(0.0, 1e-3).unwrap_err().to_string().contains("bit_radius"));
    }

    #[test]
    fn sample_round_trips_through_toml() {
        let a = spec().sample(1, 2).unwrap();
        let t = toml::to_string(&a).unwrap();
        let b: ScenarioSample = toml::from_str(&t).unwrap();
        assert_eq!(a, b);
    }

    fn range() -> impl Strategy<Value = ParamRange> {
        (0.001f64..1e6, 0.0f64..1e6).prop_map(|(a, w)| ParamRange { min: a, max: a + w })
    }

    proptest! {
        #[test]
        fn samples_respect_ranges(rpm in range(), wob in range(), imb in range(), lobes in (0u32..10, 0u32..5),
                                  seed in any::<u64>(), run in any::<u64>()) {
            let s = ScenarioSpec {
                rpm, wob_n: wob, imbalance_kg_m: imb,
                formation_lobes: CountRange { min: lobes.0, max: lobes.0 + lobes.1 },
                ..spec()
            };
            let x = s.sample(seed, run).unwrap();
            prop_assert!(x.rpm >= rpm.min && x.rpm <= rpm.max);
            prop_assert!(x.wob_n >= wob.min && x.wob_n <= wob.max);
            prop_assert!(x.imbalance_kg_m >= imb.min && x.imbalance_kg_m <= imb.max);
            prop_assert!(x.formation_lobes >= lobes.0 && x.formation_lobes <= lobes.0 + lobes.1);
            prop_assert!(x.mu_kinetic <= x.mu_static);
            prop_assert_eq!(x.clone(), s.sample(seed, run).unwrap());
        }
    }
}
