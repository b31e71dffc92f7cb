//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test file uses a different subset

use std::path::PathBuf;

/// A file in `shared/reference/` beside the repository.
pub fn reference(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/reference")
        .join(name)
}

/// A shipped scenario.
pub fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

/// A CSV with a header, as columns by name.
pub struct Csv {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of numbers.
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    /// Reads a CSV file; panics (failing the test) on anything malformed.
    pub fn load(path: &std::path::Path) -> Csv {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let header = lines
            .next()
            .expect("a header")
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().expect("a number"))
                    .collect()
            })
            .collect();
        Csv { header, rows }
    }

    /// One column by name.
    pub fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// First stance of a trajectory from its normal force (1 ms rows): touchdown time, duration
/// (ms), impulse (N·s), and the peak force after the first `skip_ms` of stance.
pub struct Stance {
    /// First time with a normal force, s.
    pub touchdown_s: f64,
    /// Rows with a normal force, ms.
    pub duration_ms: usize,
    /// ∫F_n dt, N·s.
    pub impulse_ns: f64,
    /// Largest normal force after the skipped start, N.
    pub peak_after_n: f64,
}

/// The first stance's measures.
pub fn first_stance(t: &[f64], f_normal: &[f64], skip_ms: usize) -> Stance {
    let td = f_normal.iter().position(|&f| f > 0.0).expect("a touchdown");
    let lo = (td..f_normal.len())
        .find(|&i| f_normal[i] <= 0.0)
        .unwrap_or(f_normal.len());
    Stance {
        touchdown_s: t[td],
        duration_ms: lo - td,
        impulse_ns: f_normal[td..lo].iter().sum::<f64>() * 1e-3,
        peak_after_n: f_normal[(td + skip_ms).min(lo)..lo]
            .iter()
            .cloned()
            .fold(0.0, f64::max),
    }
}
