//! Vibration labels (`normal` plus three phenomena × three severities) and the rule that turns
//! measured severity metrics into a label.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::error::{Result, ScenarioError, require_non_negative};
use super::metrics::{SeverityMetrics, WhirlDirection};

/// Severity level of a vibration phenomenon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Severity {
    /// Low amplitude.
    Low,
    /// Medium amplitude.
    Medium,
    /// High amplitude.
    High,
}

impl Severity {
    /// All severities, lowest first.
    pub const ALL: [Severity; 3] = [Severity::Low, Severity::Medium, Severity::High];

    /// Suffix used in label strings (`low`, `medium`, `high`).
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Low => "low",
            Severity::Medium => "medium",
            Severity::High => "high",
        }
    }
}

/// Vibration phenomenon without its severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phenomenon {
    /// No significant vibration.
    Normal,
    /// Torsional stick-slip.
    StickSlip,
    /// Axial bit bounce.
    BitBounce,
    /// Lateral whirl.
    Whirl,
}

/// One of the ten drilltwin labels.
///
/// String forms are `normal`, `stick_slip_low`, …, `whirl_high`; [`Display`](fmt::Display),
/// [`FromStr`] and serde all use them, so a label round-trips through TOML, JSON and Parquet text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Label {
    /// No significant vibration.
    Normal,
    /// Torsional stick-slip of the given severity.
    StickSlip(Severity),
    /// Axial bit bounce of the given severity.
    BitBounce(Severity),
    /// Lateral whirl of the given severity.
    Whirl(Severity),
}

impl Label {
    /// All ten labels in canonical order (normal, then stick-slip, bit bounce, whirl, each low → high).
    pub const ALL: [Label; 10] = [
        Label::Normal,
        Label::StickSlip(Severity::Low),
        Label::StickSlip(Severity::Medium),
        Label::StickSlip(Severity::High),
        Label::BitBounce(Severity::Low),
        Label::BitBounce(Severity::Medium),
        Label::BitBounce(Severity::High),
        Label::Whirl(Severity::Low),
        Label::Whirl(Severity::Medium),
        Label::Whirl(Severity::High),
    ];

    /// Canonical string form, e.g. `stick_slip_medium`.
    pub const fn as_str(self) -> &'static str {
        use Severity::*;
        match self {
            Label::Normal => "normal",
            Label::StickSlip(Low) => "stick_slip_low",
            Label::StickSlip(Medium) => "stick_slip_medium",
            Label::StickSlip(High) => "stick_slip_high",
            Label::BitBounce(Low) => "bit_bounce_low",
            Label::BitBounce(Medium) => "bit_bounce_medium",
            Label::BitBounce(High) => "bit_bounce_high",
            Label::Whirl(Low) => "whirl_low",
            Label::Whirl(Medium) => "whirl_medium",
            Label::Whirl(High) => "whirl_high",
        }
    }

    /// The phenomenon, without severity.
    pub fn phenomenon(self) -> Phenomenon {
        match self {
            Label::Normal => Phenomenon::Normal,
            Label::StickSlip(_) => Phenomenon::StickSlip,
            Label::BitBounce(_) => Phenomenon::BitBounce,
            Label::Whirl(_) => Phenomenon::Whirl,
        }
    }

    /// The severity, `None` for [`Label::Normal`].
    pub fn severity(self) -> Option<Severity> {
        match self {
            Label::Normal => None,
            Label::StickSlip(s) | Label::BitBounce(s) | Label::Whirl(s) => Some(s),
        }
    }

    /// Position in [`Label::ALL`] (0..10), handy as a class index.
    pub fn index(self) -> usize {
        Label::ALL.iter().position(|l| *l == self).unwrap_or(0)
    }
}

impl fmt::Display for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Label {
    type Err = ScenarioError;
    fn from_str(s: &str) -> Result<Self> {
        Label::ALL.iter().copied().find(|l| l.as_str() == s).ok_or_else(|| ScenarioError::UnknownLabel(s.to_string()))
    }
}

impl Serialize for Label {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for Label {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Lower bounds of the low, medium and high bands of one severity score.
///
/// A score below `low` means "phenomenon absent"; `[low, medium)` is Low, `[medium, high)` Medium,
/// `>= high` High. Boundaries belong to the upper band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bands {
    /// Onset of the Low band (score units).
    pub low: f64,
    /// Onset of the Medium band (score units).
    pub medium: f64,
    /// Onset of the High band (score units).
    pub high: f64,
}

impl Bands {
    /// Severity of `score`, `None` below `low` (NaN is treated as absent).
    pub fn classify(&self, score: f64) -> Option<Severity> {
        if score >= self.high {
            Some(Severity::High)
        } else if score >= self.medium {
            Some(Severity::Medium)
        } else if score >= self.low {
            Some(Severity::Low)
        } else {
            None
        }
    }

    /// `score / high`: 1 at the onset of High; used to compare different phenomena.
    pub fn normalised(&self, score: f64) -> f64 {
        score / self.high
    }

    fn check(&self, name: &str) -> Result<()> {
        require_non_negative(&format!("{name}.low"), self.low)?;
        require_non_negative(&format!("{name}.medium"), self.medium)?;
        require_non_negative(&format!("{name}.high"), self.high)?;
        if !(self.low <= self.medium && self.medium <= self.high && self.high > 0.0) {
            return Err(ScenarioError::InvalidParameter {
                name: name.to_string(),
                value: self.medium,
                reason: format!(
                    "bands must satisfy 0 <= low <= medium <= high, high > 0 (got {}, {}, {})",
                    self.low, self.medium, self.high
                ),
            });
        }
        Ok(())
    }
}

/// Configurable thresholds of [`measure_label`].
///
/// Defaults and why:
/// - **Stick-slip**, score = SSI = (ω_max − ω_min)/(2 ω_mean) of bit speed (REFERENCE P9): Low from 0.3,
///   Medium from 0.6, High from 1.0. SSI = 1 is the onset of full sticking (ω_min = 0 for a symmetric
///   oscillation), the conventional "severe" line; below 0.3 the torsional oscillation is usually
///   considered tolerable.
/// - **Bit bounce**, score = WOB fluctuation index (W_max − W_min)/(2 W_mean), the axial analogue of
///   SSI: Low from 0.2, Medium from 0.5, High from 1.0, and High as well whenever the lift-off
///   fraction reaches `lift_off_high` (1 %). An index of 1 means the WOB swings down to zero, i.e. the
///   bit leaves the bottom, which is what defines bounce as opposed to harmless WOB ripple; 0.2 is
///   above the ripple a steady PDC/roller-cone bit produces in a smooth formation (a few to ~15 %).
/// - **Whirl**, score = whirl index W = lateral shock / (Ω²·clearance) while the whirl section
///   touches the wall, 0 otherwise (see [`whirl_index`](super::metrics::whirl_index)): Low from 2,
///   Medium from 6, High from 12, and High as well whenever the orbit precesses backwards with wall
///   contact at least `backward_whirl_contact` (20 %) of the time. Severity is graded by wall
///   interaction, as the thesis grades its laboratory whirl (§6.8): a smooth orbit on the wall scores
///   ≈ 1 (its own centripetal acceleration), so Low starts where impacts at least double the shock;
///   forward whirl bouncing off the wall scores 2–12 and backward whirl (rolling on the wall, the
///   thesis's rubber-skin condition and the most damaging) 13–30 on both built-in rigs. An orbit clear
///   of the wall, or riding on it without impacts, is no whirl: it has no surface signature on either
///   rig (docs/stages/ml.md) and does not cycle the bending stress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabelThresholds {
    /// Bands on the stick-slip index (dimensionless). Default 0.3 / 0.6 / 1.0.
    pub stick_slip: Bands,
    /// Bands on the WOB fluctuation index (dimensionless). Default 0.2 / 0.5 / 1.0.
    pub bit_bounce: Bands,
    /// Lift-off fraction (0–1) at or above which bit bounce is High. Default 0.01.
    pub lift_off_high: f64,
    /// Bands on the whirl index (dimensionless). Default 2 / 6 / 12.
    pub whirl: Bands,
    /// Wall-contact fraction (0–1) at or above which a backward precession is backward whirl, High
    /// whatever its index. Default 0.2.
    pub backward_whirl_contact: f64,
}

impl Default for LabelThresholds {
    fn default() -> Self {
        Self {
            stick_slip: Bands { low: 0.3, medium: 0.6, high: 1.0 },
            bit_bounce: Bands { low: 0.2, medium: 0.5, high: 1.0 },
            lift_off_high: 0.01,
            whirl: Bands { low: 2.0, medium: 6.0, high: 12.0 },
            backward_whirl_contact: super::metrics::BACKWARD_WHIRL_CONTACT,
        }
    }
}

impl LabelThresholds {
    /// Validate the bands (ordered, non-negative) and the two fractions (0 < f <= 1).
    pub fn check(&self) -> Result<()> {
        self.stick_slip.check("stick_slip")?;
        self.bit_bounce.check("bit_bounce")?;
        self.whirl.check("whirl")?;
        if !(self.lift_off_high > 0.0 && self.lift_off_high <= 1.0) {
            return Err(ScenarioError::InvalidParameter {
                name: "lift_off_high".into(),
                value: self.lift_off_high,
                reason: "must be a fraction in (0, 1]".into(),
            });
        }
        if !(self.backward_whirl_contact > 0.0 && self.backward_whirl_contact <= 1.0) {
            return Err(ScenarioError::InvalidParameter {
                name: "backward_whirl_contact".into(),
                value: self.backward_whirl_contact,
                reason: "must be a fraction in (0, 1]".into(),
            });
        }
        Ok(())
    }
}

/// Label a window from its severity metrics.
///
/// Each phenomenon is classified on its own score (see [`LabelThresholds`]). When several are present,
/// the **dominant** one wins: the one with the largest normalised score `score / high_threshold`
/// (bit bounce forced to High by lift-off, and backward whirl, count as at least 1.0). Exact ties go
/// to stick-slip, then bit bounce, then whirl, because torsional stick-slip also drives the other two
/// (bit speed bursts excite axial and lateral modes), so it is the root cause more often than not.
/// If no phenomenon reaches its Low band the label is [`Label::Normal`]. NaN scores count as absent;
/// +∞ (e.g. SSI of a stalled bit from [`SeverityMetrics::from_window`]) counts as High and dominant.
pub fn measure_label(metrics: &SeverityMetrics, thresholds: &LabelThresholds) -> Label {
    let t = thresholds;
    let mut candidates: Vec<(f64, Label)> = Vec::with_capacity(3);

    if let Some(s) = t.stick_slip.classify(metrics.stick_slip_index) {
        candidates.push((t.stick_slip.normalised(metrics.stick_slip_index), Label::StickSlip(s)));
    }

    let lifted = metrics.lift_off_fraction >= t.lift_off_high;
    let bb = t.bit_bounce.classify(metrics.wob_fluctuation);
    if lifted || bb.is_some() {
        let mut score = t.bit_bounce.normalised(metrics.wob_fluctuation);
        let sev = if lifted {
            score = score.max(1.0);
            Severity::High
        } else {
            bb.unwrap_or(Severity::Low)
        };
        candidates.push((score, Label::BitBounce(sev)));
    }

    let backward =
        metrics.whirl_direction == WhirlDirection::Backward && metrics.contact_fraction >= t.backward_whirl_contact;
    if backward {
        candidates.push((t.whirl.normalised(metrics.whirl_index).max(1.0), Label::Whirl(Severity::High)));
    } else if let Some(s) = t.whirl.classify(metrics.whirl_index) {
        candidates.push((t.whirl.normalised(metrics.whirl_index), Label::Whirl(s)));
    }

    // Strictly greater keeps the earlier (higher-priority) phenomenon on ties.
    let mut best: Option<(f64, Label)> = None;
    for c in candidates {
        if c.0.is_nan() {
            continue;
        }
        match best {
            Some((b, _)) if c.0 <= b => {}
            _ => best = Some(c),
        }
    }
    best.map(|(_, l)| l).unwrap_or(Label::Normal)
}

/// How the label a scenario intended compares with the label measured from the downhole truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelComparison {
    /// Label the scenario was designed to produce.
    pub intended: Label,
    /// Label measured by [`measure_label`].
    pub measured: Label,
    /// Same phenomenon (severity may differ).
    pub phenomenon_agrees: bool,
    /// Same label exactly.
    pub agrees: bool,
}

impl LabelComparison {
    /// `true` when the labels differ: the run should be flagged (and usually stored with the
    /// measured label, keeping the intended one for provenance).
    pub fn is_disagreement(&self) -> bool {
        !self.agrees
    }
}

/// Compare an intended label with a measured one.
pub fn compare_labels(intended: Label, measured: Label) -> LabelComparison {
    LabelComparison {
        intended,
        measured,
        phenomenon_agrees: intended.phenomenon() == measured.phenomenon(),
        agrees: intended == measured,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Metrics with the given whirl index `w` and direction, in wall contact half of the time.
    fn metrics(ssi: f64, bb: f64, lift: f64, w: f64, dir: WhirlDirection) -> SeverityMetrics {
        SeverityMetrics {
            orbit_ratio: 1.0,
            lateral_shock_rms: 0.0,
            whirl_index: w,
            stick_slip_index: ssi,
            sticking_fraction: 0.0,
            wob_fluctuation: bb,
            wob_cv: 0.0,
            lift_off_fraction: lift,
            contact_fraction: 0.5,
            contacts_per_second: 0.0,
            precession_rate: 0.0,
            whirl_direction: dir,
        }
    }
    const N: WhirlDirection = WhirlDirection::None;

    /// Where each label sits in [`Label::ALL`]. The match is exhaustive, so a new variant does
    /// not compile until it is placed here, and the test below then checks `ALL` holds it there.
    fn canonical_position(l: Label) -> usize {
        let s = |s: Severity| Severity::ALL.iter().position(|x| *x == s).unwrap();
        match l {
            Label::Normal => 0,
            Label::StickSlip(v) => 1 + s(v),
            Label::BitBounce(v) => 4 + s(v),
            Label::Whirl(v) => 7 + s(v),
        }
    }

    #[test]
    fn ten_labels_round_trip_strings() {
        assert_eq!(Label::ALL.len(), 10);
        for (i, l) in Label::ALL.iter().enumerate() {
            assert_eq!(canonical_position(*l), i, "{l} is out of place in Label::ALL");
        }
        let mut seen = std::collections::HashSet::new();
        for (i, l) in Label::ALL.iter().enumerate() {
            let s = l.to_string();
            assert!(seen.insert(s.clone()));
            assert_eq!(s.parse::<Label>().unwrap(), *l);
            assert_eq!(l.index(), i);
        }
        assert_eq!(Label::StickSlip(Severity::Low).as_str(), "stick_slip_low");
        assert_eq!(Label::Whirl(Severity::High).as_str(), "whirl_high");
        assert!(matches!("whirl".parse::<Label>(), Err(ScenarioError::UnknownLabel(_))));
    }

    #[test]
    fn serde_uses_strings() {
        #[derive(Serialize, Deserialize)]
        struct W {
            label: Label,
        }
        let t = toml::to_string(&W { label: Label::BitBounce(Severity::Medium) }).unwrap();
        assert_eq!(t.trim(), "label = \"bit_bounce_medium\"");
        let w: W = toml::from_str("label = \"normal\"").unwrap();
        assert_eq!(w.label, Label::Normal);
        assert!(toml::from_str::<W>("label = \"stick_slip\"").is_err());
    }

    #[test]
    fn stick_slip_boundaries() {
        let t = LabelThresholds::default();
        let l = |ssi| measure_label(&metrics(ssi, 0.0, 0.0, 0.0, N), &t);
        assert_eq!(l(0.299), Label::Normal);
        assert_eq!(l(0.3), Label::StickSlip(Severity::Low));
        assert_eq!(l(0.599), Label::StickSlip(Severity::Low));
        assert_eq!(l(0.6), Label::StickSlip(Severity::Medium));
        assert_eq!(l(0.999), Label::StickSlip(Severity::Medium));
        assert_eq!(l(1.0), Label::StickSlip(Severity::High));
        assert_eq!(l(f64::NAN), Label::Normal);
        assert_eq!(l(f64::INFINITY), Label::StickSlip(Severity::High));
    }

    #[test]
    fn bit_bounce_boundaries() {
        let t = LabelThresholds::default();
        let l = |bb, lift| measure_label(&metrics(0.0, bb, lift, 0.0, N), &t);
        assert_eq!(l(0.199, 0.0), Label::Normal);
        assert_eq!(l(0.2, 0.0), Label::BitBounce(Severity::Low));
        assert_eq!(l(0.499, 0.0), Label::BitBounce(Severity::Low));
        assert_eq!(l(0.5, 0.0), Label::BitBounce(Severity::Medium));
        assert_eq!(l(0.999, 0.0), Label::BitBounce(Severity::Medium));
        assert_eq!(l(1.0, 0.0), Label::BitBounce(Severity::High));
        assert_eq!(l(0.1, 0.0099), Label::Normal);
        assert_eq!(l(0.1, 0.01), Label::BitBounce(Severity::High));
    }

    #[test]
    fn whirl_boundaries() {
        let t = LabelThresholds::default();
        let l = |w| measure_label(&metrics(0.0, 0.0, 0.0, w, WhirlDirection::Forward), &t);
        assert_eq!(l(0.0), Label::Normal);
        // A smooth orbit on the wall (its own centripetal shock, index 1) is no whirl.
        assert_eq!(l(1.0), Label::Normal);
        assert_eq!(l(1.999), Label::Normal);
        assert_eq!(l(2.0), Label::Whirl(Severity::Low));
        assert_eq!(l(5.999), Label::Whirl(Severity::Low));
        assert_eq!(l(6.0), Label::Whirl(Severity::Medium));
        assert_eq!(l(11.999), Label::Whirl(Severity::Medium));
        assert_eq!(l(12.0), Label::Whirl(Severity::High));
        assert_eq!(l(f64::NAN), Label::Normal);
        assert_eq!(l(f64::INFINITY), Label::Whirl(Severity::High));
    }

    #[test]
    fn backward_whirl_on_the_wall_is_high() {
        let t = LabelThresholds::default();
        let mut m = metrics(0.0, 0.0, 0.0, 3.0, WhirlDirection::Backward);
        assert_eq!(measure_label(&m, &t), Label::Whirl(Severity::High));
        // It also dominates a stick-slip just below High (normalised 1.0 against 0.99).
        m.stick_slip_index = 0.99;
        assert_eq!(measure_label(&m, &t), Label::Whirl(Severity::High));
        // Backward precession without sustained contact is not backward whirl.
        m.stick_slip_index = 0.0;
        m.contact_fraction = 0.19;
        assert_eq!(measure_label(&m, &t), Label::Whirl(Severity::Low));
        // ... and without any wall interaction (index 0) there is no whirl at all.
        m.whirl_index = 0.0;
        assert_eq!(measure_label(&m, &t), Label::Normal);
    }

    #[test]
    fn dominant_phenomenon_wins() {
        let t = LabelThresholds::default();
        // SSI 0.7/1.0 = 0.7 vs bounce 0.9/1.0 = 0.9 → bounce.
        assert_eq!(measure_label(&metrics(0.7, 0.9, 0.0, 0.0, N), &t), Label::BitBounce(Severity::Medium));
        // whirl 10.8/12 = 0.9 vs SSI 0.8 → whirl.
        assert_eq!(measure_label(&metrics(0.8, 0.0, 0.0, 10.8, N), &t), Label::Whirl(Severity::Medium));
        // Exact tie → stick-slip.
        assert_eq!(measure_label(&metrics(0.5, 0.5, 0.0, 6.0, N), &t), Label::StickSlip(Severity::Low));
        // Lift-off forces at least 1.0, beating SSI 0.95.
        assert_eq!(measure_label(&metrics(0.95, 0.3, 0.2, 0.0, N), &t), Label::BitBounce(Severity::High));
    }

    #[test]
    fn comparison_flags_disagreement() {
        let c = compare_labels(Label::StickSlip(Severity::High), Label::StickSlip(Severity::Medium));
        assert!(c.is_disagreement() && c.phenomenon_agrees);
        let c = compare_labels(Label::Normal, Label::Normal);
        assert!(!c.is_disagreement() && c.phenomenon_agrees);
        let c = compare_labels(Label::Whirl(Severity::Low), Label::BitBounce(Severity::Low));
        assert!(c.is_disagreement() && !c.phenomenon_agrees);
    }

    #[test]
    fn thresholds_partial_override_from_toml() {
        let t: LabelThresholds =
            toml::from_str("lift_off_high = 0.05\n[whirl]\nlow = 0.1\nmedium = 0.3\nhigh = 0.6\n").unwrap();
        assert_eq!(t.stick_slip, LabelThresholds::default().stick_slip);
        assert_eq!(t.whirl.medium, 0.3);
        assert_eq!(t.lift_off_high, 0.05);
        assert!(toml::from_str::<LabelThresholds>("lift_of_high = 0.05").is_err());
    }

    #[test]
    fn invalid_thresholds() {
        let mut t = LabelThresholds::default();
        assert!(t.check().is_ok());
        t.whirl.medium = 0.01;
        assert!(t.check().unwrap_err().to_string().contains("whirl"));
        let t = LabelThresholds { lift_off_high: 0.0, ..LabelThresholds::default() };
        assert!(t.check().unwrap_err().to_string().contains("lift_off_high"));
        let t = LabelThresholds { backward_whirl_contact: 1.5, ..LabelThresholds::default() };
        assert!(t.check().unwrap_err().to_string().contains("backward_whirl_contact"));
    }
}
