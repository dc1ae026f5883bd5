//! Reader for the BROAD trial CSV files (see tests/data/broad/README.md),
//! and the magnet-on stretch of trials 32-36, shared by the tests and
//! examples that read them.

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

/// Samples in a second at the trials' 28.6 Hz.
const SECOND: usize = 29;

/// The stretch of a trial while its magnet stays fixed to the board: the
/// longest run of samples whose second's median field deviation exceeds
/// half the trial's 90th percentile (the magnet's offset, 58 down to 6 uT;
/// a second's median ignores brief excursions), less a second at each end,
/// where the magnet is being placed or removed (in trial 32 those moments
/// err by 70 degrees). The longest run, not first to last: trial 36's
/// small magnet (5 uT) leaves a short excursion half a minute after its
/// removal above the threshold.
pub fn magnet_on(rows: &[Row]) -> Vec<Row> {
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut all: Vec<f64> = rows.iter().map(|r| r.deviation).collect();
    let threshold = 0.5 * {
        all.sort_by(f64::total_cmp);
        all[all.len() * 9 / 10]
    };
    let half = SECOND / 2;
    let on: Vec<bool> = (0..rows.len())
        .map(|i| {
            let window = &rows[i.saturating_sub(half)..(i + half + 1).min(rows.len())];
            median(&mut window.iter().map(|r| r.deviation).collect()) > threshold
        })
        .collect();
    let (mut longest, mut start) = (0..0, None);
    for i in 0..=on.len() {
        match (on.get(i).copied().unwrap_or(false), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if i - s > longest.len() {
                    longest = s..i;
                }
                start = None;
            }
            _ => {}
        }
    }
    if longest.len() <= 2 * SECOND {
        return vec![];
    }
    rows[longest.start + SECOND..longest.end - SECOND].to_vec()
}
