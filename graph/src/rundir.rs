//! Run directories and atomic file writes.
//!
//! A run directory holds `graph.yaml` (the resolved graph), `run.json` (per-node status,
//! timings, versions, params), `log.txt` and `nodes/<id>/` with each node's artifacts.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Why a run directory could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The folder already holds a finished or started run.
    #[error("`{}` already holds a run (it has a run.json)", .0.display())]
    Occupied(PathBuf),
    /// The folder holds no run to resume.
    #[error("`{}` holds no run (no run.json)", .0.display())]
    NoRun(PathBuf),
    /// A file-system error.
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        /// What was attempted.
        action: &'static str,
        /// On which path.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// A run directory on disk.
#[derive(Clone, Debug)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// Creates `root` (and parents). Refuses a folder that already holds a run unless `overwrite`.
    pub fn create(root: &Path, overwrite: bool) -> Result<Self, RunDirError> {
        if root.join("run.json").exists() && !overwrite {
            return Err(RunDirError::Occupied(root.to_path_buf()));
        }
        std::fs::create_dir_all(root).map_err(|source| RunDirError::Io {
            action: "create",
            path: root.into(),
            source,
        })?;
        Ok(RunDir { root: root.to_path_buf() })
    }

    /// Opens an existing run directory (to resume the run in it).
    pub fn open(root: &Path) -> Result<Self, RunDirError> {
        if !root.join("run.json").is_file() {
            return Err(RunDirError::NoRun(root.to_path_buf()));
        }
        Ok(RunDir { root: root.to_path_buf() })
    }

    /// The default location for a new run of graph `name`: `runs/<name>-<UTC time>`.
    pub fn default_path(base: &Path, name: &str) -> PathBuf {
        let stamp = utc_stamp(SystemTime::now());
        let mut path = base.join(format!("{name}-{stamp}"));
        let mut n = 2;
        while path.exists() {
            path = base.join(format!("{name}-{stamp}-{n}"));
            n += 1;
        }
        path
    }

    /// The folder itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The artifact folder of node `id` (not created until the node asks for it).
    pub fn node_dir(&self, id: &str) -> PathBuf {
        self.root.join("nodes").join(id)
    }

    /// Writes `name` inside the run directory atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, RunDirError> {
        let path = self.root.join(name);
        write_atomic(&path, bytes).map_err(|source| RunDirError::Io { action: "write", path: path.clone(), source })?;
        Ok(path)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so
/// readers never see a half-written file and a crash leaves the old file intact.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// [`write_atomic`] with the content written by `fill` into the temporary file (so a large
/// encoding can go straight to disk instead of into a buffer first).
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "file".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        fill(&mut f)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Copies `from` to `to` atomically (a temporary file and a rename, replacing `to`) and
/// returns the size. Never a hard link: two run directories, or a run directory and the
/// node cache, must not share a file, or an edit in one would change the other. The
/// kernel's `copy_file_range` underneath shares the blocks where the file system can
/// (reflinks on Btrfs and XFS), so the copy costs no space there.
pub fn copy_atomic(from: &Path, to: &Path) -> std::io::Result<u64> {
    let mut bytes = 0;
    write_atomic_with(to, |f| {
        let mut src = std::fs::File::open(from)?;
        bytes = std::io::copy(&mut src, f)?;
        Ok(())
    })?;
    Ok(bytes)
}

/// `YYYYMMDD-HHMMSS` in UTC.
pub fn utc_stamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, (rem % 3600) / 60, rem % 60)
}

/// Proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn stamps_utc_dates() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101-000000");
        assert_eq!(utc_stamp(UNIX_EPOCH + Duration::from_secs(1_796_000_000)), "20261130-005320");
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"1").unwrap();
        write_atomic(&p, b"2").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"2");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn refuses_to_reuse_a_run_directory() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::create(dir.path(), false).unwrap();
        run.write("run.json", b"{}").unwrap();
        assert!(matches!(RunDir::create(dir.path(), false), Err(RunDirError::Occupied(_))));
        assert!(RunDir::create(dir.path(), true).is_ok());
    }
}
