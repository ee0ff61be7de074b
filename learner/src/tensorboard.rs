//! Learning curves for TensorBoard: an event file (`events.out.tfevents.*`) of scalar summaries
//! written beside `train.jsonl` and `league.jsonl`, so `tensorboard --logdir out/train` shows
//! every logged number per update.
//!
//! The format is TensorFlow's TFRecord of `Event` protobufs (tensorflow/core/util/event.proto,
//! summary.proto): each record is its length (u64, little-endian), the masked CRC-32C of those
//! eight bytes, the bytes, and their masked CRC-32C. The crates that write it bring TensorFlow's
//! generated protos with an older protobuf runtime; the three messages needed are defined here
//! with prost, which this workspace already builds. `learner/bench/read_tfevents.py` reads a
//! file back with TensorBoard's own loader.

use std::io::Write;
use std::path::{Path, PathBuf};

use prost::Message;

/// `tensorflow.Event`: the fields this writer uses.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Event {
    /// Seconds since the Unix epoch.
    #[prost(double, tag = "1")]
    pub wall_time: f64,
    /// The update the values belong to.
    #[prost(int64, tag = "2")]
    pub step: i64,
    /// What the event carries.
    #[prost(oneof = "What", tags = "3, 5")]
    pub what: Option<What>,
}

/// An event's payload.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum What {
    /// The first event of a file: `brain.Event:2`.
    #[prost(string, tag = "3")]
    FileVersion(String),
    /// Scalar values.
    #[prost(message, tag = "5")]
    Summary(Summary),
}

/// `tensorflow.Summary`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct Summary {
    /// The values.
    #[prost(message, repeated, tag = "1")]
    pub value: Vec<SummaryValue>,
}

/// `tensorflow.Summary.Value` with a `simple_value`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct SummaryValue {
    /// The chart's name (`/` groups charts).
    #[prost(string, tag = "1")]
    pub tag: String,
    /// The value: a member of the `value` oneof in summary.proto, so it is written even when
    /// it is 0 (a plain proto3 float field would leave a zero out, and TensorBoard would see a
    /// value without a number and drop it).
    #[prost(oneof = "ValueKind", tags = "2")]
    pub value: Option<ValueKind>,
}

/// What a summary value holds.
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum ValueKind {
    /// A scalar.
    #[prost(float, tag = "2")]
    SimpleValue(f32),
}

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), as TFRecord uses.
pub fn crc32c(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0x82F6_3B78
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    for b in bytes {
        c = TABLE[((c ^ u32::from(*b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// TFRecord's masked CRC: rotated right by 15 bits plus a constant.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    let c = crc32c(bytes);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// One TFRecord around `data`.
pub fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// The records of a TFRecord file, each checked against its CRCs.
pub fn read_records(bytes: &[u8]) -> Result<Vec<Vec<u8>>, String> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let head = bytes
            .get(at..at + 12)
            .ok_or_else(|| format!("a truncated record header at byte {at}"))?;
        let (len, crc) = head.split_at(8);
        if masked_crc(len).to_le_bytes() != crc {
            return Err(format!("a bad length CRC at byte {at}"));
        }
        let n = usize::try_from(u64::from_le_bytes(len.try_into().unwrap_or_default()))
            .map_err(|e| e.to_string())?;
        let data = bytes
            .get(at + 12..at + 12 + n)
            .ok_or_else(|| format!("a truncated record at byte {at}"))?;
        let crc = bytes
            .get(at + 12 + n..at + 16 + n)
            .ok_or_else(|| format!("a truncated record CRC at byte {at}"))?;
        if masked_crc(data).to_le_bytes() != crc {
            return Err(format!("a bad data CRC at byte {at}"));
        }
        out.push(data.to_vec());
        at += 16 + n;
    }
    Ok(out)
}

fn unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Writes scalar summaries to one event file, flushing after every step's values so a
/// running TensorBoard sees each update as it lands.
#[derive(Debug)]
pub struct EventWriter {
    file: std::fs::File,
    path: PathBuf,
}

impl EventWriter {
    /// A new event file in `dir` (created if missing).
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "localhost".into());
        let path = dir.join(format!(
            "events.out.tfevents.{}.{host}.{}",
            unix_s() as u64,
            std::process::id()
        ));
        let mut w = Self {
            file: std::fs::File::create(&path)?,
            path,
        };
        w.write(&Event {
            wall_time: unix_s(),
            step: 0,
            what: Some(What::FileVersion("brain.Event:2".into())),
        })?;
        Ok(w)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, e: &Event) -> std::io::Result<()> {
        self.file.write_all(&record(&e.encode_to_vec()))?;
        self.file.flush()
    }

    /// Writes `values` (tag, value) at `step`, leaving out non-finite values.
    pub fn scalars(&mut self, step: i64, values: &[(String, f32)]) -> std::io::Result<()> {
        let value = values
            .iter()
            .filter(|(_, v)| v.is_finite())
            .map(|(tag, v)| SummaryValue {
                tag: tag.clone(),
                value: Some(ValueKind::SimpleValue(*v)),
            })
            .collect();
        self.write(&Event {
            wall_time: unix_s(),
            step,
            what: Some(What::Summary(Summary { value })),
        })
    }

    /// Every number in a JSON log line, tagged by its path (`terms/contact_event`), under
    /// `prefix`; `step_key` (e.g. "update") is the step and not written as a value.
    pub fn json_line(
        &mut self,
        prefix: &str,
        line: &serde_json::Value,
        step_key: &str,
    ) -> std::io::Result<()> {
        let step = line.get(step_key).and_then(|s| s.as_i64()).unwrap_or(0);
        let mut values = Vec::new();
        flatten(prefix, line, step_key, &mut values);
        self.scalars(step, &values)
    }
}

/// A run's log: one JSON line per update in `NAME.jsonl`, and the same numbers as TensorBoard
/// scalars (tags `NAME/...`) in an event file beside it.
#[derive(Debug)]
pub struct RunLog {
    jsonl: std::fs::File,
    events: EventWriter,
    name: String,
}

impl RunLog {
    /// `dir/NAME.jsonl` and an event file in `dir`.
    pub fn create(dir: &Path, name: &str) -> std::io::Result<Self> {
        Ok(Self {
            jsonl: std::fs::File::create(dir.join(format!("{name}.jsonl")))?,
            events: EventWriter::create(dir)?,
            name: name.to_string(),
        })
    }

    /// Appends `line` (its `update` field is the TensorBoard step).
    pub fn write<T: serde::Serialize>(&mut self, line: &T) -> std::io::Result<()> {
        let v = serde_json::to_value(line)?;
        writeln!(self.jsonl, "{v}")?;
        self.events.json_line(&self.name, &v, "update")
    }
}

fn flatten(prefix: &str, v: &serde_json::Value, skip: &str, out: &mut Vec<(String, f32)>) {
    match v {
        serde_json::Value::Number(n) => {
            if let Some(x) = n.as_f64() {
                out.push((prefix.to_string(), x as f32));
            }
        }
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                if k != skip {
                    flatten(&format!("{prefix}/{k}"), x, "", out);
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_published_check_value() {
        // RFC 3720 (iSCSI), appendix B.4: CRC-32C of "123456789" is 0xE3069283; of 32 zero
        // bytes, 0x8A9136AA.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
    }

    #[test]
    fn an_event_file_reads_back_value_for_value() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path()).unwrap();
        let line = serde_json::json!({"update": 7, "kl": 0.01, "terms": {"contact_event": 3.5},
                                      "note": "text", "bad": null, "zero": 0});
        w.json_line("train", &line, "update").unwrap();
        w.scalars(
            8,
            &[("train/kl".into(), f32::NAN), ("train/ok".into(), 1.0)],
        )
        .unwrap();
        let name = w.path().file_name().unwrap().to_string_lossy().to_string();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        let bytes = std::fs::read(w.path()).unwrap();
        let records = read_records(&bytes).unwrap();
        assert_eq!(records.len(), 3);
        let events: Vec<Event> = records
            .iter()
            .map(|r| Event::decode(r.as_slice()).unwrap())
            .collect();
        assert_eq!(
            events[0].what,
            Some(What::FileVersion("brain.Event:2".into()))
        );
        let Some(What::Summary(s)) = &events[1].what else {
            panic!("{:?}", events[1]);
        };
        assert_eq!(events[1].step, 7);
        let tags: Vec<(&str, Option<ValueKind>)> = s
            .value
            .iter()
            .map(|v| (v.tag.as_str(), v.value.clone()))
            .collect();
        let simple = |x| Some(ValueKind::SimpleValue(x));
        assert_eq!(
            tags,
            [
                ("train/kl", simple(0.01)),
                ("train/terms/contact_event", simple(3.5)),
                ("train/zero", simple(0.0)),
            ]
        );
        let Some(What::Summary(s)) = &events[2].what else {
            panic!("{:?}", events[2]);
        };
        assert_eq!(s.value.len(), 1, "the NaN is left out");
        // A flipped byte is found.
        let mut bad = bytes.clone();
        let k = bad.len() - 6;
        bad[k] ^= 1;
        assert!(read_records(&bad).is_err());
    }
}
