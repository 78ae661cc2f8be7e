//! Recorded trajectories as CSV, with columns named like the FMU's variables.

use crate::closed_loop::Trajectory;
use std::io::Write;

/// CSV columns, in the order of [`crate::closed_loop::Sample::values`].
pub const COLUMNS: [&str; 32] = [
    "time",
    "master.q[1]",
    "master.q[2]",
    "master.x[1]",
    "master.x[2]",
    "master.fh[1]",
    "master.fh[2]",
    "master.f[1]",
    "master.f[2]",
    "master.d[1]",
    "master.d[2]",
    "master.dHat[1]",
    "master.dHat[2]",
    "slave.q[1]",
    "slave.q[2]",
    "slave.x[1]",
    "slave.x[2]",
    "slave.fe[1]",
    "slave.fe[2]",
    "slave.f[1]",
    "slave.f[2]",
    "slave.d[1]",
    "slave.d[2]",
    "slave.dHat[1]",
    "slave.dHat[2]",
    "error.dx[1]",
    "error.dx[2]",
    "error.df[1]",
    "error.df[2]",
    "contact.force[1]",
    "contact.force[2]",
    "contact.penetration",
];

/// The three-link CSV columns (`(x, y, φ)` task space), in [`Sample::row`] order.
///
/// [`Sample::row`]: crate::closed_loop::Sample::row
pub const COLUMNS_3: [&str; 47] = [
    "time",
    "master.q[1]",
    "master.q[2]",
    "master.q[3]",
    "master.x[1]",
    "master.x[2]",
    "master.x[3]",
    "master.fh[1]",
    "master.fh[2]",
    "master.fh[3]",
    "master.f[1]",
    "master.f[2]",
    "master.f[3]",
    "master.d[1]",
    "master.d[2]",
    "master.d[3]",
    "master.dHat[1]",
    "master.dHat[2]",
    "master.dHat[3]",
    "slave.q[1]",
    "slave.q[2]",
    "slave.q[3]",
    "slave.x[1]",
    "slave.x[2]",
    "slave.x[3]",
    "slave.fe[1]",
    "slave.fe[2]",
    "slave.fe[3]",
    "slave.f[1]",
    "slave.f[2]",
    "slave.f[3]",
    "slave.d[1]",
    "slave.d[2]",
    "slave.d[3]",
    "slave.dHat[1]",
    "slave.dHat[2]",
    "slave.dHat[3]",
    "error.dx[1]",
    "error.dx[2]",
    "error.dx[3]",
    "error.df[1]",
    "error.df[2]",
    "error.df[3]",
    "contact.force[1]",
    "contact.force[2]",
    "contact.force[3]",
    "contact.penetration",
];

/// The CSV columns for arms of `n` joints ([`COLUMNS`] for two, [`COLUMNS_3`] for three).
pub fn columns(n: usize) -> Option<&'static [&'static str]> {
    match n {
        2 => Some(&COLUMNS),
        3 => Some(&COLUMNS_3),
        _ => None,
    }
}

/// Writes a trajectory of arms with `N` joints as CSV ([`columns`]`(N)`; [`write_csv`] is
/// its `N = 2` case).
pub fn write_csv_n<const N: usize>(
    traj: &Trajectory<N>,
    mut out: impl Write,
) -> std::io::Result<()> {
    let names = columns(N).ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("no CSV columns for arms of {N} joints"),
        )
    })?;
    writeln!(out, "{}", names.join(","))?;
    for s in &traj.samples {
        for (i, v) in s.values_iter().enumerate() {
            if i > 0 {
                out.write_all(b",")?;
            }
            write!(out, "{v:?}")?;
        }
        out.write_all(b"\n")?;
    }
    out.flush()
}

/// Writes the trajectory as CSV: a header row, then one row per sample. Floats are written
/// with Rust's shortest round-trip representation, so reading them back is exact.
pub fn write_csv(traj: &Trajectory<2>, out: impl Write) -> std::io::Result<()> {
    write_csv_n(traj, out)
}

/// Reads a CSV written by [`write_csv`] back (header checked).
pub fn read_csv(text: &str) -> Result<Vec<[f64; COLUMNS.len()]>, String> {
    let mut lines = text.lines();
    let header = lines.next().ok_or("empty CSV")?;
    if header != COLUMNS.join(",") {
        return Err(format!("unexpected header: {header}"));
    }
    lines
        .enumerate()
        .map(|(i, l)| {
            let mut row = [0.0; COLUMNS.len()];
            let mut n = 0;
            for (k, f) in l.split(',').enumerate() {
                if k >= row.len() {
                    return Err(format!("row {}: too many fields", i + 2));
                }
                row[k] = f
                    .parse()
                    .map_err(|e| format!("row {}, column {}: {e}", i + 2, COLUMNS[k]))?;
                n += 1;
            }
            if n != row.len() {
                return Err(format!("row {}: {n} fields, expected {}", i + 2, row.len()));
            }
            Ok(row)
        })
        .collect()
}
