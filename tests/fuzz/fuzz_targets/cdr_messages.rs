//! CDR decoding (the decoder rustdds uses) of every message type the nodes subscribe to, then
//! the nodes' validation: `Ok` or a typed error, never a panic. The first byte picks the type.
#![no_main]

use std::sync::OnceLock;

use byteorder::LittleEndian;
use libfuzzer_sys::fuzz_target;
use risk_guidance::geo::Georef;
use risk_guidance::ros::convert::{
    goal_from_pose, reference_from_msg, state_from_odometry, time_s, tracks_from_msg,
};
use risk_guidance::ros::{Clock, Odometry, PoseStamped, RadarTrackArray, ReferencePath};
use risk_guidance::terrain::Terrain;
use serde::de::DeserializeOwned;

fn terrain() -> &'static Terrain {
    static T: OnceLock<Terrain> = OnceLock::new();
    T.get_or_init(|| {
        let z = (0..64 * 64).map(|i| (i % 64) as f32 * 10.0).collect();
        Terrain::new(64, 64, 30.0, z, Georef::synthetic()).unwrap()
    })
}

fn decode<T: DeserializeOwned>(b: &[u8]) -> Option<T> {
    cdr_encoding::from_bytes::<T, LittleEndian>(b).ok().map(|(m, _)| m)
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, b)) = data.split_first() else {
        return;
    };
    let t = terrain();
    match kind % 5 {
        0 => {
            if let Some(m) = decode::<Odometry>(b) {
                let _ = state_from_odometry(&m, t, "map");
            }
        }
        1 => {
            if let Some(m) = decode::<RadarTrackArray>(b) {
                let _ = tracks_from_msg(&m, t, "map");
            }
        }
        2 => {
            if let Some(m) = decode::<ReferencePath>(b) {
                let _ = reference_from_msg(&m, t, "map");
            }
        }
        3 => {
            if let Some(m) = decode::<PoseStamped>(b) {
                let _ = goal_from_pose(&m, t, "map");
            }
        }
        _ => {
            if let Some(m) = decode::<Clock>(b) {
                let _ = time_s(&m.clock);
            }
        }
    }
});
