//! Mapping files (`datasets/mappings/*.toml`): which topic and field feed which
//! surface channel, in which unit, and how channels are aligned.
//!
//! ```toml
//! [alignment]
//! rate_hz = 100.0        # common grid rate, Hz (> 0)
//! gap_factor = 3.0       # a gap is an interval > gap_factor x nominal period (> 1)
//! method = "linear"      # "linear" (interpolation) or "as_of" (last value at or before)
//! anti_alias = true      # linear: average a channel faster than the grid over each grid interval
//!
//! [[channels]]
//! channel = "rotary_speed"          # motor_current | axial_acceleration | rotary_speed | hook_load | surface_torque | bit_speed
//! topic = "/top_drive/joint_states"
//! field = "velocity[top_drive]"     # decoder-specific, see `decode`
//! unit = "rpm"                      # named unit, converted to SI (rpm -> rad/s = x 2π/60)
//! time = "log_time"                 # or "header_stamp"
//! nominal_rate_hz = 50.0            # optional; default: median sample interval
//! optional = false                  # true: a recording without it is still whole
//!
//! [[channels]]
//! channel = "hook_load"
//! topic = "/surface/hook_load"
//! field = "value"
//! scale = 1000.0                    # instead of `unit`: SI = raw * scale + offset
//! offset = 0.0
//! ```
//!
//! [`MappingSpec`] is the raw serde form (unknown keys rejected); [`MappingSpec::check`]
//! validates every field, naming the TOML key in the error, and returns a
//! [`ValidMapping`]. The crate itself does not parse TOML: callers deserialize
//! with the `toml` crate (or any serde format) and then call `check()`.

use serde::{Deserialize, Serialize};

use super::error::{RecordingError, Result};

/// Measurement channels a rig records, each with a fixed SI unit: the five surface channels
/// of a rig floor, and the bit speed that test rigs (an encoder on the lower disc) and
/// downhole tools record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SensorChannel {
    /// Top-drive motor current, A.
    MotorCurrent,
    /// Axial acceleration at surface, m/s².
    AxialAcceleration,
    /// Rotary (top-drive) speed, rad/s.
    RotarySpeed,
    /// Hook load, N.
    HookLoad,
    /// Surface torque, N·m.
    SurfaceTorque,
    /// Rotary speed of the bit (or a test rig's lower disc), rad/s. Not a surface
    /// measurement: the classifier never uses it; `calibrate` matches its stick-slip index
    /// and sticking fraction when a recording has it.
    BitSpeed,
}

impl SensorChannel {
    /// All channels, in column order.
    pub const ALL: [Self; 6] = [
        Self::MotorCurrent,
        Self::AxialAcceleration,
        Self::RotarySpeed,
        Self::HookLoad,
        Self::SurfaceTorque,
        Self::BitSpeed,
    ];

    /// Name used in mapping files and column names.
    pub fn name(self) -> &'static str {
        match self {
            Self::MotorCurrent => "motor_current",
            Self::AxialAcceleration => "axial_acceleration",
            Self::RotarySpeed => "rotary_speed",
            Self::HookLoad => "hook_load",
            Self::SurfaceTorque => "surface_torque",
            Self::BitSpeed => "bit_speed",
        }
    }

    /// SI unit of the channel's values after conversion.
    pub fn si_unit(self) -> &'static str {
        match self {
            Self::MotorCurrent => "A",
            Self::AxialAcceleration => "m/s^2",
            Self::RotarySpeed => "rad/s",
            Self::HookLoad => "N",
            Self::SurfaceTorque => "N*m",
            Self::BitSpeed => "rad/s",
        }
    }

    /// Parses a mapping-file name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

impl std::fmt::Display for SensorChannel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Named units: (name, SI unit it converts to, factor). Factors are exact
/// definitions (g0 = 9.80665, lbf = 4.4482216152605 N, ft = 0.3048 m).
const UNITS: &[(&str, &str, f64)] = &[
    ("A", "A", 1.0),
    ("mA", "A", 1e-3),
    ("kA", "A", 1e3),
    ("m/s^2", "m/s^2", 1.0),
    ("m/s2", "m/s^2", 1.0),
    ("g", "m/s^2", 9.80665),
    ("rad/s", "rad/s", 1.0),
    ("rpm", "rad/s", std::f64::consts::TAU / 60.0),
    ("deg/s", "rad/s", std::f64::consts::PI / 180.0),
    ("N", "N", 1.0),
    ("kN", "N", 1e3),
    ("lbf", "N", 4.448_221_615_260_5),
    ("klbf", "N", 4_448.221_615_260_5),
    ("kgf", "N", 9.80665),
    ("N*m", "N*m", 1.0),
    ("N.m", "N*m", 1.0),
    ("Nm", "N*m", 1.0),
    ("kN*m", "N*m", 1e3),
    ("kN.m", "N*m", 1e3),
    ("kNm", "N*m", 1e3),
    ("ft*lbf", "N*m", 0.3048 * 4.448_221_615_260_5),
    ("ft.lbf", "N*m", 0.3048 * 4.448_221_615_260_5),
    ("kft*lbf", "N*m", 304.8 * 4.448_221_615_260_5),
];

/// Which clock stamps a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeSource {
    /// MCAP message log time (recorder receive time). Default: every message
    /// has it and all channels share the recorder's clock.
    #[default]
    LogTime,
    /// `header.stamp` (sensor acquisition time) for types with a header; use
    /// when transport latency jitter matters more than clock agreement.
    HeaderStamp,
}

/// Resampling method of the alignment stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlignMethod {
    /// Linear interpolation between the two samples bracketing each grid time.
    #[default]
    Linear,
    /// As-of join: the last sample at or before each grid time.
    AsOf,
}

/// `[alignment]` table (raw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlignmentSpec {
    /// Grid rate, Hz. Default 100.
    pub rate_hz: f64,
    /// Gap threshold as a multiple of the nominal sample period. Default 3.
    pub gap_factor: f64,
    /// Resampling method. Default linear.
    pub method: AlignMethod,
    /// With `linear`: a channel sampled faster than the grid is averaged over each grid interval
    /// instead of point-sampled (see `recordings::align`), so its content above the grid's
    /// Nyquist rate is not folded onto the grid. Default true; false gives plain interpolation.
    pub anti_alias: bool,
}

impl Default for AlignmentSpec {
    fn default() -> Self {
        Self { rate_hz: 100.0, gap_factor: 3.0, method: AlignMethod::Linear, anti_alias: true }
    }
}

/// One `[[channels]]` entry (raw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Surface channel name (see [`SensorChannel::name`]).
    pub channel: String,
    /// MCAP topic.
    pub topic: String,
    /// Field inside the message (decoder-specific; see `decode`).
    pub field: String,
    /// Named source unit (e.g. `rpm`, `kN`); exclusive with `scale`/`offset`.
    #[serde(default)]
    pub unit: Option<String>,
    /// SI = raw * scale + offset. Default 1.
    #[serde(default)]
    pub scale: Option<f64>,
    /// SI = raw * scale + offset, in SI units. Default 0.
    #[serde(default)]
    pub offset: Option<f64>,
    /// Clock used for this channel. Default log time.
    #[serde(default)]
    pub time: TimeSource,
    /// Nominal sample rate, Hz (for gap detection). Default: median interval.
    #[serde(default)]
    pub nominal_rate_hz: Option<f64>,
    /// The channel is expected in some recordings only (e.g. the bit speed of the runs that
    /// exported their downhole truth): its absence does not make a recording `partial`.
    /// Default false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub optional: bool,
}

/// A mapping file (raw serde form).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingSpec {
    /// Alignment settings.
    #[serde(default)]
    pub alignment: AlignmentSpec,
    /// Channel mappings.
    #[serde(default)]
    pub channels: Vec<ChannelSpec>,
    /// Where the recording's measured depth is (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<DepthSpec>,
}

/// `[depth]`: the recording's measured depth (string length below the rotary table), one value
/// per file, from a key of an MCAP Metadata record. It keys the damage-rate lookup by
/// operating point (life).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthSpec {
    /// Name of the Metadata record (e.g. `drilltwin.run`, or a rig's own `well`).
    pub record: String,
    /// Key within it whose value is the depth, as a decimal number.
    pub key: String,
    /// Unit of the value: `m` (default) or `ft`.
    #[serde(default)]
    pub unit: Option<String>,
}

/// A checked `[depth]`: record, key and the factor to metres.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidDepth {
    /// Metadata record name.
    pub record: String,
    /// Key.
    pub key: String,
    /// Metres per unit of the value.
    pub to_m: f64,
}

impl ValidDepth {
    /// The depth (m) from a file's Metadata records `(name, map)`, or why there is none; the
    /// first record of that name that has the key counts.
    pub fn find(
        &self,
        records: &[(String, std::collections::BTreeMap<String, String>)],
    ) -> std::result::Result<f64, String> {
        let Some(text) = records.iter().filter(|(n, _)| *n == self.record).find_map(|(_, m)| m.get(&self.key)) else {
            let names: Vec<&str> = records.iter().map(|(n, _)| n.as_str()).collect();
            return Err(format!(
                "no depth: no Metadata record `{}` with key `{}` (records: {names:?})",
                self.record, self.key
            ));
        };
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(v * self.to_m),
            _ => Err(format!(
                "no depth: Metadata `{}` key `{}` is {text:?}, expected a depth > 0 as a decimal number",
                self.record, self.key
            )),
        }
    }
}

/// Affine conversion to SI: `si = raw * scale + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitConversion {
    /// Multiplier.
    pub scale: f64,
    /// Additive term, SI units.
    pub offset: f64,
}

impl UnitConversion {
    /// Identity (source already SI).
    pub const IDENTITY: Self = Self { scale: 1.0, offset: 0.0 };

    /// Converts a raw value to SI.
    #[inline]
    pub fn apply(&self, raw: f64) -> f64 {
        raw * self.scale + self.offset
    }

    /// Conversion for a named unit to `si_unit`, if known and of that dimension.
    pub fn named(unit: &str, si_unit: &str) -> Option<Self> {
        UNITS.iter().find(|(n, si, _)| *n == unit && *si == si_unit).map(|&(_, _, scale)| Self { scale, offset: 0.0 })
    }

    /// The named units that convert to `si_unit` (for error messages).
    pub fn accepted(si_unit: &str) -> Vec<&'static str> {
        UNITS.iter().filter(|x| x.1 == si_unit).map(|x| x.0).collect()
    }

    /// Converts an SI value back to the raw unit (the inverse of [`Self::apply`]).
    #[inline]
    pub fn invert(&self, si: f64) -> f64 {
        (si - self.offset) / self.scale
    }
}

/// Checked alignment parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignParams {
    /// Grid rate, Hz (> 0, finite).
    pub rate_hz: f64,
    /// Gap factor (> 1, finite).
    pub gap_factor: f64,
    /// Method.
    pub method: AlignMethod,
    /// Average channels faster than the grid (with [`AlignMethod::Linear`]).
    pub anti_alias: bool,
}

/// One checked channel mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidChannel {
    /// Target channel.
    pub channel: SensorChannel,
    /// MCAP topic.
    pub topic: String,
    /// Field.
    pub field: String,
    /// Conversion to SI.
    pub conversion: UnitConversion,
    /// Clock.
    pub time: TimeSource,
    /// Whether a recording without this channel is still whole (see [`ChannelSpec::optional`]).
    pub optional: bool,
    /// Nominal rate, Hz, if configured.
    pub nominal_rate_hz: Option<f64>,
}

/// A checked mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidMapping {
    /// Alignment parameters.
    pub alignment: AlignParams,
    /// Channel mappings, one per surface channel at most.
    pub channels: Vec<ValidChannel>,
    /// Where the measured depth is, if configured.
    pub depth: Option<ValidDepth>,
}

impl DepthSpec {
    fn check(&self) -> Result<ValidDepth> {
        if self.record.is_empty() {
            return Err(bad("depth.record", "name the MCAP Metadata record that holds the depth"));
        }
        if self.key.is_empty() {
            return Err(bad("depth.key", "name the key of the record whose value is the depth"));
        }
        let to_m = match self.unit.as_deref().unwrap_or("m") {
            "m" => 1.0,
            "ft" => 0.3048,
            other => return Err(bad("depth.unit", format!("`{other}`: expected `m` or `ft`"))),
        };
        Ok(ValidDepth { record: self.record.clone(), key: self.key.clone(), to_m })
    }
}

fn bad(key: impl Into<String>, reason: impl Into<String>) -> RecordingError {
    RecordingError::Mapping { key: key.into(), reason: reason.into() }
}

impl MappingSpec {
    /// Validates every field; the error names the offending key.
    ///
    /// Not compiled as a doctest because this module is moved between crates
    /// (the crate path differs); the same checks run in the unit tests
    /// (`bad_mappings_name_the_key`, `rpm_is_exactly_two_pi_over_sixty`).
    ///
    /// ```ignore
    /// use drilltwin::recordings::{MappingSpec, SensorChannel, RecordingError};
    /// let spec: MappingSpec = toml::from_str(r#"
    ///     [[channels]]
    ///     channel = "rotary_speed"
    ///     topic = "/rig/rpm"
    ///     field = "data"
    ///     unit = "rpm"
    /// "#).unwrap();
    /// let valid = spec.check().unwrap();
    /// assert_eq!(valid.channels[0].channel, SensorChannel::RotarySpeed);
    /// assert_eq!(valid.channels[0].conversion.apply(60.0), std::f64::consts::TAU);
    ///
    /// let mut bad = spec.clone();
    /// bad.alignment.rate_hz = 0.0;
    /// match bad.check() {
    ///     Err(RecordingError::Mapping { key, .. }) => assert_eq!(key, "alignment.rate_hz"),
    ///     other => panic!("{other:?}"),
    /// }
    /// ```
    pub fn check(&self) -> Result<ValidMapping> {
        let a = &self.alignment;
        if !(a.rate_hz.is_finite() && a.rate_hz > 0.0) {
            return Err(bad("alignment.rate_hz", format!("must be a finite rate > 0 Hz, got {}", a.rate_hz)));
        }
        if !(a.gap_factor.is_finite() && a.gap_factor > 1.0) {
            return Err(bad(
                "alignment.gap_factor",
                format!(
                    "must be finite and > 1 (a gap is longer than gap_factor x the nominal period), got {}",
                    a.gap_factor
                ),
            ));
        }
        if self.channels.is_empty() {
            return Err(bad("channels", "no [[channels]] entries; map at least one topic"));
        }
        let mut out: Vec<ValidChannel> = Vec::with_capacity(self.channels.len());
        for (i, c) in self.channels.iter().enumerate() {
            let key = |k: &str| format!("channels[{i}].{k}");
            let channel = SensorChannel::from_name(&c.channel).ok_or_else(|| {
                let names: Vec<&str> = SensorChannel::ALL.iter().map(|c| c.name()).collect();
                bad(key("channel"), format!("unknown channel `{}`; expected one of {}", c.channel, names.join(", ")))
            })?;
            if out.iter().any(|o| o.channel == channel) {
                return Err(bad(key("channel"), format!("channel `{channel}` is mapped twice")));
            }
            if c.topic.is_empty() {
                return Err(bad(key("topic"), "must not be empty"));
            }
            if c.field.is_empty() {
                return Err(bad(key("field"), "must not be empty"));
            }
            let conversion = match (&c.unit, c.scale, c.offset) {
                (Some(_), Some(_), _) => {
                    return Err(bad(key("scale"), "give either `unit` or `scale`/`offset`, not both"));
                }
                (Some(_), None, Some(_)) => {
                    return Err(bad(key("offset"), "give either `unit` or `scale`/`offset`, not both"));
                }
                (Some(u), None, None) => UnitConversion::named(u, channel.si_unit()).ok_or_else(|| {
                    let ok: Vec<&str> = UNITS.iter().filter(|x| x.1 == channel.si_unit()).map(|x| x.0).collect();
                    bad(
                        key("unit"),
                        format!(
                            "unit `{u}` cannot be converted to {} for `{channel}`; accepted: {}",
                            channel.si_unit(),
                            ok.join(", ")
                        ),
                    )
                })?,
                (None, scale, offset) => {
                    let scale = scale.unwrap_or(1.0);
                    let offset = offset.unwrap_or(0.0);
                    if !(scale.is_finite() && scale != 0.0) {
                        return Err(bad(key("scale"), format!("must be finite and non-zero, got {scale}")));
                    }
                    if !offset.is_finite() {
                        return Err(bad(key("offset"), format!("must be finite, got {offset}")));
                    }
                    UnitConversion { scale, offset }
                }
            };
            if let Some(r) = c.nominal_rate_hz
                && !(r.is_finite() && r > 0.0)
            {
                return Err(bad(key("nominal_rate_hz"), format!("must be a finite rate > 0 Hz, got {r}")));
            }
            out.push(ValidChannel {
                channel,
                topic: c.topic.clone(),
                field: c.field.clone(),
                conversion,
                time: c.time,
                nominal_rate_hz: c.nominal_rate_hz,
                optional: c.optional,
            });
        }
        Ok(ValidMapping {
            alignment: AlignParams {
                rate_hz: a.rate_hz,
                gap_factor: a.gap_factor,
                method: a.method,
                anti_alias: a.anti_alias,
            },
            channels: out,
            depth: self.depth.as_ref().map(DepthSpec::check).transpose()?,
        })
    }
}
