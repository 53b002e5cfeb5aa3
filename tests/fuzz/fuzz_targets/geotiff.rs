//! The GeoTIFF reader on arbitrary bytes: `Ok` or a typed `DemError`, never a panic, and no
//! allocation beyond the cell cap (here 2^20 cells, so libFuzzer's memory limit holds).
#![no_main]

use libfuzzer_sys::fuzz_target;
use risk_guidance::terrain::{NodataPolicy, read_geotiff_from};

fuzz_target!(|data: &[u8]| {
    let policy = NodataPolicy {
        max_cells: 1 << 20,
        ..NodataPolicy::default()
    };
    let path = std::path::Path::new("fuzz.tif");
    if let Ok(t) = read_geotiff_from(std::io::Cursor::new(data), path, &policy) {
        assert!(t.rows() >= 2 && t.cols() >= 2);
        assert!(t.rows() * t.cols() <= 1 << 20);
        assert!(t.cell_size_m().is_finite() && t.cell_size_m() > 0.0);
    }
});
