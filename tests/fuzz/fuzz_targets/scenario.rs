//! The scenario parser and validator on arbitrary text: `Ok` or a typed `ConfigError`, never a
//! panic, never an unbounded allocation or run (every size- and time-setting value is bounded).
#![no_main]

use libfuzzer_sys::fuzz_target;
use risk_guidance::sim::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // DEM paths resolve against an empty directory: the parser, not the real DEMs, is fuzzed.
    let none = std::path::Path::new("/nonexistent-fuzz-data");
    if let Ok(sc) = Scenario::from_yaml(text, "fuzz", Some(none), None) {
        assert!(sc.terrain.rows() >= 2 && !sc.radars.is_empty());
        assert!(sc.limits.h_min_agl_m < sc.limits.h_max_agl_m);
    }
});
