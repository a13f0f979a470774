//! What ingesting one decoded recording gives: the recording aligned onto the surface grid,
//! its per-channel statistics, and its status with the problems found, in the words the
//! `recordings` dataset records; and the rule that names a recording's trip.
//!
//! No file is read here: the `ingest` stage opens and decodes the file ([`read_mcap`](super::read_mcap)),
//! calls [`ingest_recording`] and writes the rows.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{AlignedFrame, Recording, RecordingError, SensorChannel, ValidMapping, align};

/// The `recordings.status` of a file: the one contract `classify` and the notebooks read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IngestStatus {
    /// Every mapped channel read, nothing wrong.
    Ok,
    /// Read, but something is missing or was repaired (a channel, some messages, time order).
    Partial,
    /// The file's end was damaged or cut short; what precedes it was read by a linear scan.
    Recovered,
    /// Nothing usable; `error_kind` and `error` say why.
    Failed,
    /// The same content as an earlier path (sorted), which holds the rows.
    Duplicate,
}

impl IngestStatus {
    /// Every status, in the order of the column's documentation.
    pub const ALL: [IngestStatus; 5] = [Self::Ok, Self::Partial, Self::Recovered, Self::Failed, Self::Duplicate];

    /// The value of the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Partial => "partial",
            Self::Recovered => "recovered",
            Self::Failed => "failed",
            Self::Duplicate => "duplicate",
        }
    }

    /// Whether the recording has surface rows to classify.
    pub fn has_surface(self) -> bool {
        matches!(self, Self::Ok | Self::Partial | Self::Recovered)
    }
}

impl std::str::FromStr for IngestStatus {
    type Err = RecordingError;
    fn from_str(s: &str) -> Result<Self, RecordingError> {
        Self::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| RecordingError::UnknownStatus { status: s.to_string() })
    }
}

/// How a recording's trip id is derived.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TripRule {
    /// The parent directory relative to the recordings root (`root/T1/a.mcap` →
    /// `T1`, `root/T1/day2/a.mcap` → `T1/day2`); files directly in the root get
    /// the root directory's name; with an explicit file list, the parent
    /// directory's name.
    #[default]
    ParentDir,
    /// The file name without its extension (one trip per recording).
    FileStem,
    /// The same trip id for every recording.
    Constant(String),
}

impl TripRule {
    /// The trip id of the recording at `path`, found under `root` (a scanned directory) or
    /// listed explicitly (`root` = `None`). A relative directory is named after its absolute
    /// path's last component.
    pub fn trip_id(&self, root: Option<&Path>, path: &Path) -> String {
        let name = |p: &Path| {
            std::path::absolute(p).ok().and_then(|a| a.file_name().map(|n| n.to_string_lossy().into_owned()))
        };
        match self {
            TripRule::Constant(c) => c.clone(),
            TripRule::FileStem => path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
            TripRule::ParentDir => {
                let parent = path.parent().unwrap_or(Path::new(""));
                let rel = root.and_then(|r| parent.strip_prefix(r).ok()).filter(|r| !r.as_os_str().is_empty());
                match (rel, root) {
                    (Some(rel), _) => {
                        rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/")
                    }
                    (None, Some(r)) => name(r).unwrap_or_default(),
                    (None, None) => name(parent).unwrap_or_default(),
                }
            }
        }
    }
}

/// Why a decoded recording gave no surface: the `recordings.error_kind` and `error` of a
/// failed row (the stage prefixes the file name).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IngestFailure {
    /// Failure category (docs/stages/ingest.md).
    pub kind: &'static str,
    /// What went wrong.
    pub message: String,
}

/// A recording aligned onto the surface grid, with what the `recordings` row says about it.
#[derive(Debug, Clone)]
pub struct IngestedSurface {
    /// The aligned grid (times on the recording's clock, from `t0_ns`).
    pub frame: AlignedFrame,
    /// Grid time of the first row (`t_s` = 0 in `recording_surface`).
    pub origin: f64,
    /// Log time of `t_s` = 0, ns since the Unix epoch.
    pub aligned_start_ns: i64,
    /// Names of the channels with samples (mapping order).
    pub channels: Vec<String>,
    /// Mean sample rate per channel, in [`SensorChannel::ALL`] order.
    pub rates: [Option<f64>; SensorChannel::ALL.len()],
    /// Mapped messages decoded into samples.
    pub decoded: i64,
    /// Gaps: channel, start and end (s, relative to `origin`), nominal period (s).
    pub gaps: Vec<(SensorChannel, f64, f64, f64)>,
    /// Ok, partial or recovered.
    pub status: IngestStatus,
    /// Category of the first problem; `None` when ok.
    pub error_kind: Option<&'static str>,
    /// The problems, `; `-joined; `None` when ok.
    pub error: Option<String>,
}

/// Saturating `u64` → `i64` (times and counts of the `recordings` row).
pub fn ns(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

/// Aligns a decoded recording onto the mapping's grid and says what is wrong with it: a
/// recording without any sample, or whose channels do not align, fails; a missing channel,
/// undecodable messages, time running backwards and a damaged or cut end make it partial (or
/// recovered). A failure of a recovered file names the cause of the recovery too.
pub fn ingest_recording(rec: &Recording, mapping: &ValidMapping) -> Result<IngestedSurface, IngestFailure> {
    surface(rec, mapping).map_err(|(kind, e)| {
        // A cut with nothing usable before it failed because of the cut; a damaged end
        // over a whole data section did not cause the failure but is still reported.
        let (kind, message) = match &rec.summary.recovery {
            Some(r) if r.offset.is_some() => (r.cause.error_kind(), format!("{}; {e}", r.reason)),
            Some(r) => (kind, format!("{e}; also: {}", r.reason)),
            None => (kind, e),
        };
        IngestFailure { kind, message }
    })
}

fn surface(rec: &Recording, mapping: &ValidMapping) -> Result<IngestedSurface, (&'static str, String)> {
    let series: Vec<_> = rec.series.iter().filter(|s| !s.t_s.is_empty()).cloned().collect();
    if series.is_empty() {
        let topics: Vec<&str> = mapping.channels.iter().map(|c| c.topic.as_str()).collect();
        return Err(if rec.plan.assignments.is_empty() {
            let file_topics: Vec<&str> = rec.summary.topics.iter().map(|t| t.topic.as_str()).collect();
            let kind = if rec.summary.message_count == 0 { "empty" } else { "no_mapped_topics" };
            (
                kind,
                format!(
                    "no mapped topics: none of the mapping's topics {topics:?} is in the file (file topics: \
                     {file_topics:?}, {} messages)",
                    rec.summary.message_count
                ),
            )
        } else {
            ("empty", format!("mapped topics {topics:?} are present but have no messages"))
        });
    }
    let frame = align(&series, &mapping.alignment).map_err(|e| (e.kind(), e.to_string()))?;
    let origin = frame.t_s.first().copied().unwrap_or(0.0);
    let aligned_start_ns = ns(rec.t0_ns).saturating_add((origin * 1e9).round() as i64);
    let mut channels = Vec::new();
    let mut rates = [None; SensorChannel::ALL.len()];
    let mut decoded = 0i64;
    for s in &series {
        channels.push(s.channel.name().to_string());
        if let Some(i) = SensorChannel::ALL.iter().position(|&c| c == s.channel) {
            rates[i] = s.stats.mean_rate_hz;
        }
        decoded += s.stats.count as i64;
    }
    let gaps =
        frame.gaps.iter().map(|g| (g.channel, g.start_s - origin, g.end_s - origin, g.nominal_period_s)).collect();

    // (kind, message); the first kind names the row's error_kind.
    let mut problems: Vec<(&'static str, String)> = Vec::new();
    for (c, topic) in &rec.plan.missing {
        problems.push(("missing_channel", format!("channel {c} missing (topic {topic} not in file)")));
    }
    let optional = |c: SensorChannel| mapping.channels.iter().any(|m| m.channel == c && m.optional);
    for s in rec.series.iter().filter(|s| s.t_s.is_empty() && !optional(s.channel)) {
        problems
            .push(("missing_channel", format!("channel {} missing (topic {} has no messages)", s.channel, s.topic)));
    }
    if let Some(f) = rec.failures.first() {
        let kind = if rec.failures.iter().all(|f| f.reason.starts_with("non-finite")) {
            "non_finite_values"
        } else {
            "decode_failures"
        };
        problems.push((
            kind,
            format!(
                "{} mapped messages did not decode; first: topic {} sequence {} log time {} ns: {}",
                rec.failures.len(),
                f.topic,
                f.sequence,
                f.log_time_ns,
                f.reason
            ),
        ));
    }
    for b in &rec.backwards {
        problems.push((
            "time_backwards",
            format!(
                "time runs backwards on topic {} ({} samples earlier than their predecessor; first at message {}: \
                 {:.9} s after {:.9} s); samples were sorted by time",
                b.topic, b.steps, b.first_message_index, b.first_to_s, b.first_from_s
            ),
        ));
    }
    if let Some(r) = &rec.summary.recovery {
        // First: the reason the recording is not whole outranks what is missing from it.
        problems.insert(0, (r.cause.error_kind(), r.reason.clone()));
    }
    let (status, error_kind, error) = if problems.is_empty() {
        (IngestStatus::Ok, None, None)
    } else {
        let status = if rec.summary.recovery.is_some() { IngestStatus::Recovered } else { IngestStatus::Partial };
        (status, Some(problems[0].0), Some(problems.into_iter().map(|p| p.1).collect::<Vec<_>>().join("; ")))
    };
    Ok(IngestedSurface { frame, origin, aligned_start_ns, channels, rates, decoded, gaps, status, error_kind, error })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recordings::testing::{Layout, Payload, TestChannel, write_mcap};
    use crate::recordings::{MappingSpec, McapFile, read_mcap};
    use std::path::PathBuf;

    const T0: u64 = 1_700_000_000_000_000_000;

    fn mapping() -> ValidMapping {
        let text = "[alignment]\nrate_hz = 10.0\ngap_factor = 3.0\n\n[[channels]]\nchannel = \"motor_current\"\n\
                    topic = \"/mc\"\nfield = \"value\"\n\n[[channels]]\nchannel = \"hook_load\"\ntopic = \"/hook\"\n\
                    field = \"data\"\n";
        toml::from_str::<MappingSpec>(text).unwrap().check().unwrap()
    }

    /// `/mc` at 10 Hz for 2 s (JSON), optionally `/hook` at 10 Hz over the same span.
    fn recording(with_hook: bool) -> Recording {
        recording_with(with_hook, &mapping())
    }

    fn recording_with(with_hook: bool, m: &ValidMapping) -> Recording {
        let t = |i: usize| T0 + i as u64 * 100_000_000;
        let mut ch = vec![TestChannel {
            topic: "/mc".into(),
            kind: "json",
            messages: (0..21).map(|i| (t(i), Payload::Json(i as f64))).collect(),
        }];
        if with_hook {
            ch.push(TestChannel {
                topic: "/hook".into(),
                kind: "float64",
                messages: (0..21).map(|i| (t(i), Payload::Float64(1000.0))).collect(),
            });
        }
        let bytes = write_mcap(&ch, Layout::ALL[0]);
        let f = McapFile::from_bytes("t.mcap", bytes).unwrap();
        read_mcap(&f, m).unwrap()
    }

    #[test]
    fn a_whole_recording_is_ok_on_a_grid_from_its_start() {
        let s = ingest_recording(&recording(true), &mapping()).unwrap();
        assert_eq!(s.status, IngestStatus::Ok);
        assert_eq!((s.error_kind, s.error.as_deref()), (None, None));
        // 2 s at 10 Hz, both ends included: 21 grid points from the first sample.
        assert_eq!(s.frame.t_s.len(), 21);
        assert_eq!(s.origin, 0.0);
        assert_eq!(s.aligned_start_ns, T0 as i64);
        assert_eq!(s.channels, ["motor_current", "hook_load"]);
        assert_eq!(s.decoded, 42);
        assert!(s.gaps.is_empty());
        let mc = SensorChannel::ALL.iter().position(|&c| c == SensorChannel::MotorCurrent).unwrap();
        assert!((s.rates[mc].unwrap() - 10.0).abs() < 1e-9, "{:?}", s.rates);
    }

    #[test]
    fn an_optional_channel_may_be_absent_and_is_kept_when_present() {
        let text = "[alignment]\nrate_hz = 10.0\n\n[[channels]]\nchannel = \"motor_current\"\ntopic = \"/mc\"\n\
                    field = \"value\"\n\n[[channels]]\nchannel = \"bit_speed\"\ntopic = \"/hook\"\n\
                    field = \"data\"\noptional = true\n";
        let m = toml::from_str::<MappingSpec>(text).unwrap().check().unwrap();
        let without = ingest_recording(&recording_with(false, &m), &m).unwrap();
        assert_eq!((without.status, without.error.as_deref()), (IngestStatus::Ok, None));
        assert_eq!(without.channels, ["motor_current"]);
        let with = ingest_recording(&recording_with(true, &m), &m).unwrap();
        assert_eq!(with.status, IngestStatus::Ok);
        assert_eq!(with.channels, ["motor_current", "bit_speed"]);
        assert_eq!(with.frame.column(SensorChannel::BitSpeed).unwrap()[3], 1000.0);
    }

    #[test]
    fn a_missing_channel_makes_it_partial() {
        let s = ingest_recording(&recording(false), &mapping()).unwrap();
        assert_eq!(s.status, IngestStatus::Partial);
        assert_eq!(s.error_kind, Some("missing_channel"));
        assert_eq!(s.error.as_deref(), Some("channel hook_load missing (topic /hook not in file)"));
    }

    #[test]
    fn no_mapped_topic_fails_and_names_the_topics() {
        let other = "[alignment]\nrate_hz = 10.0\n\n[[channels]]\nchannel = \"hook_load\"\ntopic = \"/x\"\n\
                     field = \"data\"\n";
        let m = toml::from_str::<MappingSpec>(other).unwrap().check().unwrap();
        let e = ingest_recording(&recording_with(false, &m), &m).unwrap_err();
        assert_eq!(e.kind, "no_mapped_topics");
        assert!(e.message.starts_with("no mapped topics: none of the mapping's topics [\"/x\"]"), "{}", e.message);
    }

    #[test]
    fn statuses_round_trip_their_column_values() {
        for s in IngestStatus::ALL {
            assert_eq!(s.as_str().parse::<IngestStatus>().unwrap(), s);
        }
        let e = "done".parse::<IngestStatus>().unwrap_err();
        assert!(e.to_string().contains("unknown ingest status `done`"), "{e}");
        assert!(IngestStatus::Recovered.has_surface() && !IngestStatus::Duplicate.has_surface());
    }

    #[test]
    fn trip_rules() {
        let root = PathBuf::from("/data/recordings");
        let nested = root.join("T1/day2/a.mcap");
        assert_eq!(TripRule::ParentDir.trip_id(Some(&root), &nested), "T1/day2");
        assert_eq!(TripRule::ParentDir.trip_id(Some(&root), &root.join("T1/a.mcap")), "T1");
        assert_eq!(TripRule::ParentDir.trip_id(Some(&root), &root.join("a.mcap")), "recordings");
        assert_eq!(TripRule::ParentDir.trip_id(None, Path::new("/x/trip7/b.mcap")), "trip7");
        assert_eq!(TripRule::FileStem.trip_id(Some(&root), &nested), "a");
        assert_eq!(TripRule::Constant("rig".into()).trip_id(None, &nested), "rig");
    }
}
