//! Shared helpers for integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared DEM directory, or None (with a printed reason) when absent outside CI.
/// Under CI (`CI=true`) its absence is a failure.
pub fn dem_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("RISK_GUIDANCE_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dem"));
    if dir.join("srtm_bigtujunga30m_utm11.tif").exists() {
        return Some(dir);
    }
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!(
            "CI=true but the DEM fixtures are missing from {}",
            dir.display()
        );
    }
    eprintln!(
        "SKIP: DEM fixtures not found in {} (set RISK_GUIDANCE_DATA_DIR)",
        dir.display()
    );
    None
}
