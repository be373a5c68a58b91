//! The process's memory use, for long runs and `bench` (Linux: from
//! /proc/self/status; elsewhere unknown).

/// Resident and peak resident memory, MiB.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MemoryUse {
    pub rss_mb: f64,
    pub peak_rss_mb: f64,
}

/// This process's memory now, if the OS tells (`VmRSS`, `VmHWM`).
pub fn memory_use() -> Option<MemoryUse> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_status(&status)
}

fn parse_status(status: &str) -> Option<MemoryUse> {
    let field = |key: &str| -> Option<f64> {
        let line = status.lines().find(|l| l.starts_with(key))?;
        let kib: f64 = line[key.len()..].trim().trim_end_matches("kB").trim().parse().ok()?;
        Some(kib / 1024.0)
    };
    Some(MemoryUse {
        rss_mb: field("VmRSS:")?,
        peak_rss_mb: field("VmHWM:")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_resident_and_peak_memory_from_proc_status() {
        let status = "Name:\tstereoservo\nVmHWM:\t  204800 kB\nVmRSS:\t  102400 kB\n";
        assert_eq!(
            parse_status(status),
            Some(MemoryUse {
                rss_mb: 100.0,
                peak_rss_mb: 200.0
            })
        );
        assert_eq!(parse_status("Name: x\n"), None);
    }
}
