//! CSV files through the `csv` crate: trajectories, reference paths and experiment rows, with
//! readers. Floats are written in their shortest round-trip form, so a value read back is the
//! value that was written, bit for bit.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::geo::{GridGeometry, GridPoint};
use crate::planner::{RefPoint, ReferencePath};
use crate::sim::{Scenario, TrialResult};

/// A CSV file could not be written, read or understood.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be written or read, or a row does not parse.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// The csv crate's error (names the line and field).
        #[source]
        source: csv::Error,
    },
    /// A row parses but its values are unusable.
    #[error("{path}: data row {row}: field {field} = {value}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Data row (1-based, after the header).
        row: usize,
        /// The column.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        message: &'static str,
    },
    /// The file has too few rows.
    #[error("{path}: {message}")]
    Empty {
        /// The file.
        path: String,
        /// What is missing.
        message: &'static str,
    },
}

/// One plant sample of `trajectory_NNN.csv`, with the evaluator's series at that sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Time [s].
    pub t_s: f64,
    /// ENU `map` x [m].
    pub x_m: f64,
    /// ENU `map` y [m].
    pub y_m: f64,
    /// Grid row [cells].
    pub row: f64,
    /// Grid column [cells].
    pub col: f64,
    /// Heading ψ [rad] (grid convention, +column towards +row).
    pub heading_rad: f64,
    /// Altitude above sea level [m].
    pub h_asl_m: f64,
    /// Height above the (bilinear) terrain [m].
    pub h_agl_m: f64,
    /// Heading rate applied over the interval that ended at this sample [rad/s].
    pub heading_rate_rad_s: f64,
    /// Climb rate applied over the interval that ended at this sample [m/s].
    pub climb_rate_m_s: f64,
    /// Fused detectability over the threshold, `M / η`, from the evaluator.
    pub metric_over_eta: f64,
    /// Line of sight to any radar in range (0 / 1), from the evaluator.
    pub los: u8,
    /// RCS towards the most detecting (else nearest) radar [m²].
    pub sigma_m2: f64,
}

/// One point of a reference path CSV (`reference.csv`, `reference_000.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReferenceRow {
    /// Horizontal arc length from the start [m].
    pub s_m: f64,
    /// ENU `map` x [m].
    pub x_m: f64,
    /// ENU `map` y [m].
    pub y_m: f64,
    /// Grid row [cells].
    pub row: f64,
    /// Grid column [cells].
    pub col: f64,
    /// Altitude above sea level [m].
    pub h_asl_m: f64,
    /// Estimated time of arrival [s].
    pub eta_s: f64,
    /// Detection margin `η − M` at the ETA with `σ_max`.
    pub margin: f64,
}

/// Which flown reference a row of `references_NNN.csv` belongs to; each row is this followed
/// by the [`ReferenceRow`] columns ([`FlownReferenceRow`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReferenceAdoption {
    /// Reference index in the flight (0 = the first plan).
    pub reference: usize,
    /// Time the reference was adopted [s].
    pub adopted_s: f64,
}

/// One point of a flown reference: its adoption, then its columns.
pub type FlownReferenceRow = (ReferenceAdoption, ReferenceRow);

/// The rows of every reference a trial flew, the first (adopted at 0 s) and each replan.
pub fn flown_reference_rows(g: &GridGeometry, r: &TrialResult) -> Vec<FlownReferenceRow> {
    std::iter::once((0.0, &r.reference))
        .chain(r.replanned.iter().map(|(t, p)| (*t, p)))
        .enumerate()
        .flat_map(|(k, (t, p))| {
            let a = ReferenceAdoption {
                reference: k,
                adopted_s: t,
            };
            reference_rows(g, p).into_iter().map(move |q| (a, q))
        })
        .collect()
}

/// The rows of a trial's trajectory.
pub fn trajectory_rows(sc: &Scenario, r: &TrialResult) -> Vec<TrajectoryRow> {
    let g = sc.terrain.geometry();
    r.samples
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let p = g.to_map(GridPoint {
                r: s.state.r,
                c: s.state.c,
            });
            TrajectoryRow {
                t_s: s.t_s,
                x_m: p.x_m,
                y_m: p.y_m,
                row: s.state.r,
                col: s.state.c,
                heading_rad: s.state.psi_rad,
                h_asl_m: s.state.h_asl_m,
                h_agl_m: s.h_agl_m,
                heading_rate_rad_s: s.control.heading_rate_rad_s,
                climb_rate_m_s: s.control.climb_rate_m_s,
                metric_over_eta: r.series.metric_ratio[k],
                los: r.series.los[k] as u8,
                sigma_m2: r.series.sigma_m2[k],
            }
        })
        .collect()
}

/// The rows of a reference path on the grid `g`.
pub fn reference_rows(g: &GridGeometry, path: &ReferencePath) -> Vec<ReferenceRow> {
    path.points
        .iter()
        .map(|p| {
            let m = g.to_map(GridPoint { r: p.r, c: p.c });
            ReferenceRow {
                s_m: p.s_m,
                x_m: m.x_m,
                y_m: m.y_m,
                row: p.r,
                col: p.c,
                h_asl_m: p.h_asl_m,
                eta_s: p.eta_s,
                margin: p.margin,
            }
        })
        .collect()
}

/// The reference path of `rows` (grid columns, arc length, altitude, ETA and margin are taken
/// as written; `x_m`/`y_m` are informative). Refuses non-finite values, a decreasing arc length
/// and fewer than two points.
pub fn reference_from_rows(
    rows: &[ReferenceRow],
    cell_size_m: f64,
    path: &Path,
) -> Result<ReferencePath, CsvError> {
    let name = || path.display().to_string();
    if rows.len() < 2 {
        return Err(CsvError::Empty {
            path: name(),
            message: "a reference needs at least two points",
        });
    }
    let mut last_s = f64::NEG_INFINITY;
    let mut points = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        let invalid = |field, value, message| CsvError::Invalid {
            path: name(),
            row: i + 1,
            field,
            value,
            message,
        };
        for (field, v) in [
            ("s_m", r.s_m),
            ("row", r.row),
            ("col", r.col),
            ("h_asl_m", r.h_asl_m),
            ("eta_s", r.eta_s),
            ("margin", r.margin),
        ] {
            if !v.is_finite() {
                return Err(invalid(field, v, "must be finite"));
            }
        }
        if r.s_m < last_s {
            return Err(invalid("s_m", r.s_m, "arc length decreases"));
        }
        last_s = r.s_m;
        points.push(RefPoint {
            r: r.row,
            c: r.col,
            h_asl_m: r.h_asl_m,
            s_m: r.s_m,
            eta_s: r.eta_s,
            margin: r.margin,
        });
    }
    Ok(ReferencePath {
        points,
        cell_size_m,
    })
}

/// Writes `rows` with a header line to `path`.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), CsvError> {
    let err = |source| CsvError::Csv {
        path: path.display().to_string(),
        source,
    };
    let mut w = csv::Writer::from_path(path).map_err(err)?;
    for r in rows {
        w.serialize(r).map_err(err)?;
    }
    w.flush().map_err(|e| err(e.into()))
}

/// Writes `rows` with a header line to a string.
pub fn csv_string<T: Serialize>(rows: &[T]) -> Result<String, CsvError> {
    let err = |source| CsvError::Csv {
        path: "<memory>".into(),
        source,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(err)?;
    }
    let bytes = w.into_inner().map_err(|e| err(e.into_error().into()))?;
    Ok(String::from_utf8(bytes).expect("the csv writer writes UTF-8 from UTF-8 fields"))
}

/// Reads every row of the CSV file `path` (with a header line).
pub fn read_csv<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, CsvError> {
    let err = |source| CsvError::Csv {
        path: path.display().to_string(),
        source,
    };
    let mut r = csv::Reader::from_path(path).map_err(err)?;
    r.deserialize().map(|row| row.map_err(err)).collect()
}

/// Reads a reference path CSV written by [`reference_rows`] + [`write_csv`].
pub fn read_reference_csv(path: &Path, cell_size_m: f64) -> Result<ReferencePath, CsvError> {
    let rows: Vec<ReferenceRow> = read_csv(path)?;
    reference_from_rows(&rows, cell_size_m, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_round_trip_bit_for_bit() {
        let rows: Vec<ReferenceRow> = (0..50)
            .map(|k| {
                let x = (k as f64 * 0.7311).sin() * 1e3 + 1.0 / 3.0;
                ReferenceRow {
                    s_m: k as f64 * 100.0 + 0.1,
                    x_m: x,
                    y_m: -x / 7.0,
                    row: x.abs() / 13.0,
                    col: 35.000000000000014,
                    h_asl_m: 1234.5678901234567,
                    eta_s: f64::MIN_POSITIVE * k as f64,
                    margin: 7132.0 - x * 1e-9,
                }
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.csv");
        write_csv(&p, &rows).unwrap();
        let back: Vec<ReferenceRow> = read_csv(&p).unwrap();
        assert_eq!(back, rows);
    }

    #[test]
    fn reference_rows_are_validated() {
        let ok = ReferenceRow {
            s_m: 0.0,
            x_m: 0.0,
            y_m: 0.0,
            row: 1.0,
            col: 1.0,
            h_asl_m: 100.0,
            eta_s: 0.0,
            margin: 1.0,
        };
        let p = Path::new("ref.csv");
        let one = reference_from_rows(&[ok], 30.0, p).unwrap_err().to_string();
        assert!(one.contains("at least two"), "{one}");
        let mut nan = ok;
        nan.s_m = 5.0;
        nan.h_asl_m = f64::NAN;
        let e = reference_from_rows(&[ok, nan], 30.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 2") && e.contains("h_asl_m = NaN"), "{e}");
        let mut back = ok;
        back.s_m = -1.0;
        let e = reference_from_rows(&[ok, back], 30.0, p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("s_m = -1") && e.contains("decreases"), "{e}");
        let mut next = ok;
        next.s_m = 30.0;
        let r = reference_from_rows(&[ok, next], 30.0, p).unwrap();
        assert_eq!(r.points.len(), 2);
        assert_eq!(r.length_m(), 30.0);
    }
}
