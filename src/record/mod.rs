//! Outputs: a run's summary.json, timeseries.csv, run.mcap, image
//! sequences and figures; `render`'s PNGs and features.json. Every file is
//! written under a temporary name and renamed when complete, and an output
//! directory is prepared so that two runs are never mixed.

pub mod csv;
pub mod features;
pub mod figures;
pub mod frames;
pub mod live;
pub mod lock;
pub mod mcap;
pub mod memory;
pub mod outputs;
pub mod plots;
pub mod png;
pub mod recover;
pub mod summary;

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically: a sibling temporary file, then a
/// rename, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let tmp = partial_path(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// The sibling a file is written under until it is complete:
/// `<name>.partial` (a streamed file is renamed by its writer's `finish`).
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".partial");
    PathBuf::from(name)
}

/// As [`write_atomic`] for writers that take a path rather than a stream
/// and pick the format from its extension (plotters): `draw` writes
/// `<stem>.partial.<ext>`, renamed to `path` when it succeeds and removed
/// when it fails.
pub fn draw_atomic(path: &Path, draw: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let tmp = path.with_extension(format!("partial.{ext}"));
    let drawn = draw(&tmp).and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if drawn.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    drawn
}

/// Makes `dir` ready for a command's outputs. `owns` tells the names the
/// command writes (and so an earlier run of it left). If any is there the
/// directory is refused, so two runs are never mixed; with `force` exactly
/// those entries are removed first, and nothing else in the directory is
/// touched (`--out ~ --force` cannot delete a home directory). Leftover
/// `*.partial` files of a killed run are neither: the writers replace them.
/// Finally a probe file proves the directory writable, so an unwritable
/// directory fails here, before any work, naming it.
pub fn prepare_output_dir(dir: &Path, owns: &dyn Fn(&str) -> bool, force: bool) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if owns(&name) && !name.ends_with(".partial") {
            found.push((name, entry.path()));
        }
    }
    found.sort();
    if !found.is_empty() && !force {
        return Err(Error::OutputExists {
            dir: dir.to_path_buf(),
            names: found.into_iter().map(|(n, _)| n).collect(),
        });
    }
    for (_, path) in &found {
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        removed.map_err(|e| Error::io(path, e))?;
    }
    let probe = dir.join(format!(".stereoservo-probe-{}", std::process::id()));
    std::fs::File::create(&probe)
        .and_then(|mut f| f.write_all(b"probe"))
        .map_err(|e| Error::io(dir, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
