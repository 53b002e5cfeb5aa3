//! Statistics for the experiment tables (MODEL §8): mean ± SD, the 95 % CI
//! `x̄ ± t(0.975, n−1)·SD/√n`, and two-sided Welch's t-tests.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean, sample SD and the 95 % CI half-width of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Describe {
    /// Sample size.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub sd: f64,
    /// `t(0.975, n−1)·SD/√n` (NaN when n < 2).
    pub ci95_half: f64,
}

/// Quantile `p` of Student's t with `df` degrees of freedom.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).expect("df > 0").inverse_cdf(p)
}

/// Describes `x` (all NaN when empty).
pub fn describe(x: &[f64]) -> Describe {
    let n = x.len();
    if n == 0 {
        return Describe {
            n,
            mean: f64::NAN,
            sd: f64::NAN,
            ci95_half: f64::NAN,
        };
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return Describe {
            n,
            mean,
            sd: f64::NAN,
            ci95_half: f64::NAN,
        };
    }
    let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    Describe {
        n,
        mean,
        sd,
        ci95_half: t_quantile(0.975, (n - 1) as f64) * sd / (n as f64).sqrt(),
    }
}

/// Two-sided Welch's t-test p-value of `a` vs `b`; `None` when either has fewer than 2 values
/// or both variances are 0.
pub fn welch_p(a: &[f64], b: &[f64]) -> Option<f64> {
    let (da, db) = (describe(a), describe(b));
    if da.n < 2 || db.n < 2 {
        return None;
    }
    let (va, vb) = (da.sd * da.sd / da.n as f64, db.sd * db.sd / db.n as f64);
    if va + vb <= 0.0 {
        return if da.mean == db.mean {
            Some(1.0)
        } else {
            Some(0.0)
        };
    }
    let t = (da.mean - db.mean) / (va + vb).sqrt();
    let df = (va + vb).powi(2) / (va * va / (da.n - 1) as f64 + vb * vb / (db.n - 1) as f64);
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    Some(2.0 * (1.0 - dist.cdf(t.abs())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_tables() {
        // Standard t-table values.
        assert!((t_quantile(0.975, 9.0) - 2.262_157).abs() < 1e-5);
        assert!((t_quantile(0.975, 49.0) - 2.009_575).abs() < 1e-5);
        assert!((t_quantile(0.975, 1.0) - 12.706_205).abs() < 1e-4);
    }

    #[test]
    fn ci_formula() {
        // x = 1..=10: mean 5.5, SD 3.02765, CI half = 2.262157 * 3.02765 / sqrt(10) = 2.16585.
        let x: Vec<f64> = (1..=10).map(f64::from).collect();
        let d = describe(&x);
        assert!((d.mean - 5.5).abs() < 1e-12);
        assert!((d.sd - 3.027_650_354).abs() < 1e-8);
        assert!((d.ci95_half - 2.165_852).abs() < 1e-5);
    }

    #[test]
    fn welch_p_values() {
        // a = 1..5, b = 2,4,..,10: t = -1.89737, Welch df = 5.88235; two-sided p = 0.10753
        // (the incomplete-beta value, checked with numerical integration of the t density).
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [2.0, 4.0, 6.0, 8.0, 10.0];
        let p = welch_p(&a, &b).unwrap();
        assert!((p - 0.107_53).abs() < 1e-4, "{p}");
        // Identical samples: p = 1.
        assert!((welch_p(&a, &a).unwrap() - 1.0).abs() < 1e-12);
        assert!(welch_p(&a[..1], &b).is_none());
    }
}
