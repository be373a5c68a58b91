//! `stereoservo recover DIR`: what a killed run left, made readable.
//! run.mcap.partial has no summary or index and may end in a cut chunk;
//! its whole chunks are read in order (the recorder closes one every
//! simulated second) and written again as a complete run.mcap, as `mcap
//! recover` does. timeseries.csv.partial is kept up to its last whole row.
//! summary.json says `"status": "interrupted"` with what those give.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

use super::lock::LOCK_NAME;
use super::{partial_path, write_atomic};

/// What [`recover`] made of a killed run.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered {
    /// Messages kept in run.mcap (`None`: there was no run.mcap.partial).
    pub mcap_messages: Option<usize>,
    /// The log time of the last of them, s.
    pub mcap_last_s: Option<f64>,
    /// Rows kept in timeseries.csv (`None`: no timeseries.csv.partial).
    pub rows: Option<usize>,
    /// The time of the last, s.
    pub last_row_s: Option<f64>,
}

fn nothing_to_recover(dir: &Path) -> Error {
    Error::Unsupported(format!(
        "{} holds no interrupted run to recover (no run.mcap.partial or timeseries.csv.partial)",
        dir.display()
    ))
}

/// Every whole message of a cut MCAP file, written again as a complete
/// one: (messages, the last one's log time in s).
fn recover_mcap(partial: &Path, out: &Path) -> Result<(usize, Option<f64>)> {
    let bytes = std::fs::read(partial).map_err(|e| Error::io(partial, e))?;
    let bad = |e: mcap::McapError| Error::io(partial, std::io::Error::other(e.to_string()));
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into()).map_err(bad)?;
    let file = std::fs::File::create(partial_path(out)).map_err(|e| Error::io(out, e))?;
    let mut writer = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(bad)?;
    let (mut count, mut last) = (0, None);
    // The stream ends in an error where the file was cut: what came before
    // it is whole (each chunk carries its own CRC and length).
    for message in stream.map_while(|m| m.ok()) {
        writer.write(&message).map_err(bad)?;
        count += 1;
        last = Some(message.log_time as f64 * 1e-9);
    }
    writer.finish().map_err(bad)?;
    drop(writer);
    std::fs::rename(partial_path(out), out).map_err(|e| Error::io(out, e))?;
    Ok((count, last))
}

/// What a cut timeseries.csv kept.
struct KeptRows {
    rows: usize,
    /// The last row's time, s.
    last_t: Option<f64>,
    header: Vec<String>,
    /// The last row's cells.
    last: Vec<String>,
}

/// The rows of a cut CSV up to its last whole line.
fn recover_csv(partial: &Path, out: &Path) -> Result<KeptRows> {
    let text = std::fs::read_to_string(partial).map_err(|e| Error::io(partial, e))?;
    let whole = &text[..text.rfind('\n').map_or(0, |k| k + 1)];
    write_atomic(out, |w| w.write_all(whole.as_bytes()))?;
    let mut lines = whole.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(str::to_string).collect();
    let rows: Vec<&str> = lines.collect();
    let last: Vec<String> = rows
        .last()
        .map(|l| l.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    Ok(KeptRows {
        rows: rows.len(),
        last_t: last.first().and_then(|c| c.parse().ok()),
        header,
        last,
    })
}

/// Recovers the killed run in `dir`: run.mcap and timeseries.csv from
/// their `.partial`s, a summary.json with `"status": "interrupted"`, and
/// the lock and partials removed. Refused while the run still writes, or
/// where nothing was left.
pub fn recover(dir: &Path) -> Result<Recovered> {
    let lock = dir.join(LOCK_NAME);
    if let Some(pid) = std::fs::read_to_string(&lock).ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("pid ").and_then(|p| p.trim().parse::<u32>().ok()))
    }) && super::lock::alive(pid)
        && pid != std::process::id()
    {
        return Err(Error::OutputInUse {
            dir: dir.to_path_buf(),
            process: pid,
        });
    }
    let (mcap_partial, csv_partial): (PathBuf, PathBuf) = (
        partial_path(&dir.join("run.mcap")),
        partial_path(&dir.join("timeseries.csv")),
    );
    if !mcap_partial.exists() && !csv_partial.exists() {
        return Err(nothing_to_recover(dir));
    }
    let mcap = mcap_partial
        .exists()
        .then(|| recover_mcap(&mcap_partial, &dir.join("run.mcap")))
        .transpose()?;
    let csv = csv_partial
        .exists()
        .then(|| recover_csv(&csv_partial, &dir.join("timeseries.csv")))
        .transpose()?;
    // What the kept rows tell: each follower's containment error at the
    // last of them.
    let followers: Vec<serde_json::Value> = csv
        .as_ref()
        .map(|kept| {
            kept.header
                .iter()
                .zip(&kept.last)
                .filter_map(|(name, cell)| {
                    let id = name.strip_suffix("_containment_error")?;
                    Some(serde_json::json!({
                        "id": id,
                        "last_containment_error_m": cell.parse::<f64>().ok(),
                    }))
                })
                .collect()
        })
        .unwrap_or_default();
    let recovered = Recovered {
        mcap_messages: mcap.map(|(n, _)| n),
        mcap_last_s: mcap.and_then(|(_, t)| t),
        rows: csv.as_ref().map(|c| c.rows),
        last_row_s: csv.as_ref().and_then(|c| c.last_t),
    };
    let summary = serde_json::json!({
        "status": "interrupted",
        "recovered": {
            "timeseries_rows": recovered.rows,
            "last_row_t_s": recovered.last_row_s,
            "mcap_messages": recovered.mcap_messages,
            "mcap_last_log_time_s": recovered.mcap_last_s,
        },
        "followers": followers,
    });
    write_atomic(&dir.join("summary.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        writeln!(w)
    })?;
    for p in [&mcap_partial, &csv_partial, &lock] {
        let _ = std::fs::remove_file(p);
    }
    Ok(recovered)
}
