//! The worker's outbox: a finished match's report is written to disk before it is sent and
//! deleted only once the coordinator has acknowledged it (or refused it for good), so an
//! outage of any length, or the worker's own restart mid-report, loses no finished match. Each
//! new registration sends what the outbox holds before it leases anything; the coordinator
//! takes a late result as long as its match has not been leased again.
//!
//! One file per report (`<match>.<lease>.report`, the `ReportResultRequest` as protobuf),
//! written to a temporary name, synced and renamed, so a crash leaves the old file or the new,
//! never half of one. A file that does not decode is moved aside (`.corrupt`) and logged.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use prost::Message;
use proto::v1;

/// Reports older than this are dropped unsent (ms): 7 days. By then the coordinator has long
/// leased the match again, and the disk is bounded.
pub const REPORT_AGE_MS_MAX: u64 = 7 * 24 * 3_600 * 1_000;

/// Most reports an outbox holds; past it the oldest are dropped (with a warning): 100,000
/// (a few hundred bytes each).
pub const REPORTS_MAX: usize = 100_000;

const SUFFIX: &str = "report";

/// A folder of unacknowledged reports.
#[derive(Debug, Clone)]
pub struct Outbox {
    dir: PathBuf,
}

/// One stored report.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Its file.
    pub path: PathBuf,
    /// The report.
    pub report: v1::ReportResultRequest,
}

impl Outbox {
    /// The outbox in `dir` (created if missing; leftover temporary files removed).
    pub fn open(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        for e in std::fs::read_dir(dir)?.flatten() {
            if e.path().extension().is_some_and(|x| x == "tmp") {
                let _ = std::fs::remove_file(e.path());
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// `$XDG_STATE_HOME/tt-league/outbox/NAME` (or `~/.local/state/...`, or under the temporary
    /// folder): one per worker name, so two workers on one machine keep their own.
    pub fn default_dir(name: &str) -> PathBuf {
        std::env::var_os("XDG_STATE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".local/state")))
            .unwrap_or_else(std::env::temp_dir)
            .join("tt-league")
            .join("outbox")
            .join(file_part(name))
    }

    /// Its folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Stores `report` durably; returns its file.
    pub fn put(&self, report: &v1::ReportResultRequest) -> std::io::Result<PathBuf> {
        let name = format!(
            "{}.{}.{SUFFIX}",
            file_part(&report.match_id),
            file_part(&report.lease_id)
        );
        let path = self.dir.join(&name);
        let tmp = self.dir.join(format!("{name}.tmp"));
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&report.encode_to_vec())?;
            f.sync_all()?;
        }
        std::fs::rename(&tmp, &path)?;
        // The rename itself is durable once the folder is synced.
        if let Ok(d) = std::fs::File::open(&self.dir) {
            let _ = d.sync_all();
        }
        Ok(path)
    }

    /// Deletes a report (acknowledged, or refused for good).
    pub fn remove(&self, path: &Path) {
        if let Err(e) = std::fs::remove_file(path)
            && e.kind() != std::io::ErrorKind::NotFound
        {
            tracing::warn!(path = %path.display(), error = %e, "could not delete an outbox report");
        }
    }

    /// The reports waiting, oldest first; drops those past [`REPORT_AGE_MS_MAX`] or beyond
    /// [`REPORTS_MAX`], and moves aside files that do not decode.
    pub fn pending(&self) -> Vec<Entry> {
        let Ok(dir) = std::fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        let now = SystemTime::now();
        let mut files: Vec<(SystemTime, PathBuf)> = dir
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == SUFFIX))
            .map(|p| {
                let t = std::fs::metadata(&p)
                    .and_then(|m| m.modified())
                    .unwrap_or(now);
                (t, p)
            })
            .collect();
        files.sort();
        let excess = files.len().saturating_sub(REPORTS_MAX);
        let mut out = Vec::new();
        for (i, (t, path)) in files.into_iter().enumerate() {
            let age = now.duration_since(t).unwrap_or(Duration::ZERO);
            if i < excess || age > Duration::from_millis(REPORT_AGE_MS_MAX) {
                tracing::warn!(path = %path.display(), age_s = age.as_secs(), "outbox report dropped unsent (too old, or the outbox is full)");
                self.remove(&path);
                continue;
            }
            match std::fs::read(&path)
                .map_err(|e| e.to_string())
                .and_then(|b| {
                    v1::ReportResultRequest::decode(b.as_slice()).map_err(|e| e.to_string())
                }) {
                Ok(report) => out.push(Entry { path, report }),
                Err(e) => {
                    let aside = path.with_extension("corrupt");
                    tracing::error!(path = %path.display(), error = %e, "outbox report unreadable; moved aside");
                    let _ = std::fs::rename(&path, &aside);
                }
            }
        }
        out
    }
}

/// `s` as a file-name part: itself when it is short and plain (ids are), else its hash.
fn file_part(s: &str) -> String {
    let plain = !s.is_empty()
        && s.len() <= 64
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if plain {
        s.to_string()
    } else {
        use sha2::Digest;
        let h = sha2::Sha256::digest(s.as_bytes());
        h.iter().take(16).map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(m: &str, l: &str) -> v1::ReportResultRequest {
        v1::ReportResultRequest {
            worker_id: "w-1".into(),
            match_id: m.into(),
            lease_id: l.into(),
            score: vec![3, 1],
            ..Default::default()
        }
    }

    #[test]
    fn reports_survive_reopening_until_removed_and_corrupt_ones_are_set_aside() {
        let dir = tempfile::tempdir().unwrap();
        let ob = Outbox::open(dir.path()).unwrap();
        let p1 = ob.put(&report("m-1", "l-1")).unwrap();
        ob.put(&report("m-2", "l/../2")).unwrap();
        std::fs::write(dir.path().join("x.report"), b"\xff\xff not protobuf").unwrap();
        std::fs::write(dir.path().join("y.report.tmp"), b"half").unwrap();
        let again = Outbox::open(dir.path()).unwrap();
        let pending = again.pending();
        let ids: Vec<_> = pending.iter().map(|e| e.report.match_id.as_str()).collect();
        assert_eq!(pending.len(), 2, "{ids:?}");
        assert!(ids.contains(&"m-1") && ids.contains(&"m-2"));
        assert!(dir.path().join("x.corrupt").exists());
        assert!(!dir.path().join("y.report.tmp").exists());
        again.remove(&p1);
        assert_eq!(again.pending().len(), 1);
        // Every file stays inside the folder, whatever the ids hold.
        for e in std::fs::read_dir(dir.path()).unwrap().flatten() {
            assert_eq!(e.path().parent().unwrap(), dir.path());
        }
    }
}
