//! Files written atomically: the daemon's state and calibration files.

use std::io::Write;
use std::path::Path;

/// Writes `header` then `text` to `path` atomically: a new temporary file beside it (created
/// exclusively, mode 0600), fsync, rename over `path`, fsync of the directory. The daemon's
/// state and calibration files.
pub fn write_text_atomic(path: &Path, header: &str, text: &str) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::Builder::new()
        .prefix(".rt-daemon-")
        .suffix(".tmp")
        .tempfile_in(dir)?;
    tmp.write_all(header.as_bytes())?;
    tmp.write_all(text.as_bytes())?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    std::fs::File::open(dir).and_then(|d| d.sync_all())
}
