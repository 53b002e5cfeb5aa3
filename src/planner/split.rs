//! Risk-A*'s radar tests of one point, split over two rayon tasks when there are many sites.
//!
//! The fused metric is a maximum over the sites (MODEL §3) and a threshold test on it is an OR
//! over the sites, so the tests of two disjoint halves of the sites combine exactly: the
//! maximum of the halves' maxima (each `0` when no site sees the point) and the OR of their
//! answers. The value does not depend on the split, on the order of the sites or on the number
//! of threads (with one thread `rayon::join` runs both halves in turn); only the wall time does.
//! Below [`SPLIT_MIN_SITES`] sites one call does all (a join costs more than a few LOS rays).

use crate::radar::{DetectionModel, LosMemo, RadarSite};
use crate::terrain::{GridPoint3, Terrain};

/// The fewest sites for which a point's test is split over two tasks.
pub(crate) const SPLIT_MIN_SITES: usize = 8;

/// Runs `f` on the whole of `sites`, or on its two halves in parallel, combining with `join`.
/// `memo` (resized to one entry per site, its altitudes forgotten: the point is a new one)
/// carries each site's LOS probe from call to call ([`LosMemo::probe`]).
fn split<T: Send>(
    sites: &[RadarSite],
    memo: &mut Vec<LosMemo>,
    f: impl Fn(&[RadarSite], &mut [LosMemo]) -> T + Sync,
    join: impl FnOnce(T, T) -> T,
) -> T {
    memo.resize(sites.len(), LosMemo::default());
    memo.iter_mut().for_each(LosMemo::moved);
    if sites.len() < SPLIT_MIN_SITES {
        return f(sites, memo);
    }
    let mid = sites.len() / 2;
    let (a, b) = sites.split_at(mid);
    let (ma, mb) = memo.split_at_mut(mid);
    let (x, y) = rayon::join(|| f(a, ma), || f(b, mb));
    join(x, y)
}

/// [`DetectionModel::max_metric`] with the aspect unknown (`σ_max`): the same value.
pub(crate) fn max_metric(
    det: &DetectionModel,
    terrain: &Terrain,
    pt: GridPoint3,
    sites: &[RadarSite],
    memo: &mut Vec<LosMemo>,
) -> f64 {
    split(
        sites,
        memo,
        |s, m| det.max_metric_memo(terrain, pt, None, s, m),
        f64::max,
    )
}

/// [`DetectionModel::exceeds`] with the aspect unknown: the same answer.
pub(crate) fn exceeds(
    det: &DetectionModel,
    terrain: &Terrain,
    pt: GridPoint3,
    sites: &[RadarSite],
    memo: &mut Vec<LosMemo>,
) -> bool {
    split(
        sites,
        memo,
        |s, m| det.exceeds_memo(terrain, pt, None, s, m),
        |x, y| x || y,
    )
}

/// [`DetectionModel::metric_at_least`] with the aspect unknown: the same answer.
pub(crate) fn metric_at_least(
    det: &DetectionModel,
    terrain: &Terrain,
    pt: GridPoint3,
    sites: &[RadarSite],
    threshold: f64,
    memo: &mut Vec<LosMemo>,
) -> bool {
    split(
        sites,
        memo,
        |s, _| det.metric_at_least(terrain, pt, None, s, threshold),
        |x, y| x || y,
    )
}

/// `sites` reordered with the even indices first, then the odd ones: the halves of
/// [`split`] then take every other site, so sites listed by region (a belt, a cluster) fall
/// evenly on both tasks.
pub(crate) fn interleaved(sites: Vec<RadarSite>) -> Vec<RadarSite> {
    if sites.len() < SPLIT_MIN_SITES {
        return sites;
    }
    let (mut even, mut odd): (Vec<_>, Vec<_>) = (Vec::new(), Vec::new());
    for (i, s) in sites.into_iter().enumerate() {
        if i % 2 == 0 {
            even.push(s)
        } else {
            odd.push(s)
        }
    }
    even.append(&mut odd);
    even
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radar::RadarEquation;
    use crate::rcs::RcsModel;
    use crate::terrain::SyntheticTerrain;

    /// Split and whole tests agree at every point of a lattice over the default synthetic
    /// terrain with 12 sites (interleaved or not), and the lattice has both seen and hidden
    /// points.
    #[test]
    fn split_tests_equal_the_whole_test() {
        let t = SyntheticTerrain::default().generate().unwrap();
        let det = DetectionModel::new(RadarEquation::default(), RcsModel::default(), 0.0);
        let (rows, cols) = (t.rows() as f64, t.cols() as f64);
        let sites: Vec<RadarSite> = (0..12)
            .map(|k| {
                let (r, c) = (
                    rows * (0.05 + 0.9 * ((k * 7) % 12) as f64 / 11.0),
                    cols * (0.05 + 0.9 * k as f64 / 11.0),
                );
                RadarSite::on_terrain(&t, r, c, 15.0)
            })
            .collect();
        let mixed = interleaved(sites.clone());
        assert_eq!(mixed.len(), sites.len());
        let (mut seen, mut hidden) = (0, 0);
        // One memo carried over every point, as the search does: probes from other points.
        let (mut m1, mut m2) = (Vec::new(), Vec::new());
        for i in 0..40 {
            for j in 0..40 {
                let (r, c) = (
                    (i as f64 + 0.37) * rows / 40.0,
                    (j as f64 + 0.61) * cols / 40.0,
                );
                for agl in [20.0, 150.0, 600.0] {
                    let pt = GridPoint3 {
                        r,
                        c,
                        h_asl_m: t.elevation(r, c) + agl,
                    };
                    let whole = det.max_metric(&t, pt, None, &sites);
                    let split_whole = max_metric(&det, &t, pt, &sites, &mut m1);
                    assert_eq!(split_whole.to_bits(), whole.to_bits());
                    let split_mixed = max_metric(&det, &t, pt, &mixed, &mut m2);
                    assert_eq!(split_mixed.to_bits(), whole.to_bits());
                    let ex = det.exceeds(&t, pt, None, &sites);
                    assert_eq!(exceeds(&det, &t, pt, &mixed, &mut m2), ex);
                    for f in [0.25, 1.0] {
                        let th = f * det.eta();
                        assert_eq!(
                            metric_at_least(&det, &t, pt, &mixed, th, &mut m1),
                            det.metric_at_least(&t, pt, None, &sites, th)
                        );
                    }
                    if ex { seen += 1 } else { hidden += 1 }
                }
            }
        }
        assert!(seen > 100 && hidden > 100, "seen {seen}, hidden {hidden}");
    }
}
