//! Reader for the BROAD trial CSV files (see tests/data/broad/README.md),
//! shared by tests/real_recordings.rs and examples/broad.rs.

use std::path::Path;

/// One row of a trial.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Time from the trial start, s.
    pub t: f64,
    /// Magnetometer, body frame (x forward, y right, z down), uT.
    pub mag: [f64; 3],
    /// Reference roll, degrees.
    pub roll: f64,
    /// Reference pitch, degrees.
    pub pitch: f64,
    /// Reference heading against magnetic north, degrees.
    pub heading: f64,
    /// In the motion phase (the benchmark scores only these).
    pub moving: bool,
    /// Distance of the measured field from the undisturbed one, uT.
    pub deviation: f64,
}

/// Reads a trial; malformed lines are errors naming file and line.
pub fn read(path: &Path) -> Result<Vec<Row>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = vec![];
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}:{}: {e}", path.display(), i + 1))?;
        if f.len() != 12 {
            return Err(format!("{}:{}: expected 12 fields", path.display(), i + 1));
        }
        rows.push(Row {
            t: f[0],
            mag: [f[1], f[2], f[3]],
            roll: f[7],
            pitch: f[8],
            heading: f[9],
            moving: f[10] == 1.0,
            deviation: f[11],
        });
    }
    Ok(rows)
}
