//! The Rust mirrors match `msg/msg/*.msg`: field names, types and order; constants too.

use risk_guidance::ros::*;
use serde::Serialize;

/// `(type, name)` fields and `(type, name, value)` constants of a `.msg` file.
type Parsed = (Vec<(String, String)>, Vec<(String, String, String)>);

/// Parses a `.msg` file into (fields, constants), skipping comments.
fn parse(name: &str) -> Parsed {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("msg/msg")
        .join(format!("{name}.msg"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    parse_text(&text)
}

fn parse_text(text: &str) -> Parsed {
    let (mut fields, mut consts) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let mut it = line.splitn(2, char::is_whitespace);
        let ty = it.next().unwrap().to_string();
        let rest = it.next().unwrap().trim();
        if let Some((n, v)) = rest.split_once('=') {
            consts.push((ty, n.trim().to_string(), v.trim().to_string()));
        } else {
            fields.push((ty, rest.to_string()));
        }
    }
    (fields, consts)
}

/// The JSON kind a ROS type serializes to.
fn kind_ok(ros_type: &str, v: &serde_json::Value) -> bool {
    if ros_type.ends_with(']') {
        return v.is_array();
    }
    match ros_type {
        "string" => v.is_string(),
        "bool" => v.is_boolean(),
        "float64" | "float32" => v.is_f64(),
        t if t.starts_with("uint") || t.starts_with("int") => v.is_u64() || v.is_i64(),
        _ => v.is_object(),
    }
}

fn check<M: RosMessage + Serialize + Default>() {
    let name = M::TYPE.split('/').nth(1).unwrap();
    let (fields, _) = parse(name);
    check_fields::<M>(&fields);
}

fn check_fields<M: RosMessage + Serialize + Default>(fields: &[(String, String)]) {
    let declared: Vec<(String, String)> = M::FIELDS
        .iter()
        .map(|(t, n)| (t.to_string(), n.to_string()))
        .collect();
    assert_eq!(declared, fields, "{}: FIELDS differ from the .msg", M::TYPE);
    // The struct itself: serde field order and value kinds.
    let v = serde_json::to_value(M::default()).unwrap();
    let obj = v.as_object().unwrap();
    let keys: Vec<&String> = obj.keys().collect();
    let names: Vec<&String> = fields.iter().map(|f| &f.1).collect();
    assert_eq!(
        keys,
        names,
        "{}: struct fields differ from the .msg",
        M::TYPE
    );
    for (ty, n) in fields {
        assert!(
            kind_ok(ty, &obj[n]),
            "{}: field {n} does not serialize as {ty}",
            M::TYPE
        );
    }
}

#[test]
fn mirrors_match_msg_files() {
    check::<RadarTrack>();
    check::<RadarTrackArray>();
    check::<GuidanceCommand>();
    check::<ReferenceWaypoint>();
    check::<ReferencePath>();
    check::<PlanStatus>();
    check::<MpcStatus>();
    check::<TrackStatus>();
    check::<BridgeStatus>();
}

/// The action's goal, result and feedback mirrors against `msg/action/*.action`.
#[test]
fn action_mirrors_match_the_action_file() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("msg/action/ComputeReferencePath.action");
    let text = std::fs::read_to_string(&path).unwrap();
    let parts: Vec<&str> = text.split("\n---\n").collect();
    assert_eq!(parts.len(), 3, "goal --- result --- feedback");
    check_fields::<ComputeReferencePathGoal>(&parse_text(parts[0]).0);
    check_fields::<ComputeReferencePathResult>(&parse_text(parts[1]).0);
    check_fields::<ComputeReferencePathFeedback>(&parse_text(parts[2]).0);
}

#[test]
fn every_msg_file_has_a_mirror_and_constants_match() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("msg/msg");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .trim_end_matches(".msg")
                .to_string()
        })
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "BridgeStatus",
            "GuidanceCommand",
            "MpcStatus",
            "PlanStatus",
            "RadarTrack",
            "RadarTrackArray",
            "ReferencePath",
            "ReferenceWaypoint",
            "TrackStatus"
        ]
    );
    let (_, c) = parse("GuidanceCommand");
    let want = [
        ("MODE_NORMAL", GuidanceCommand::MODE_NORMAL as u64),
        ("MODE_STALL", GuidanceCommand::MODE_STALL as u64),
        ("MODE_FALLBACK", GuidanceCommand::MODE_FALLBACK as u64),
        (
            "MODE_GOAL_REACHED",
            GuidanceCommand::MODE_GOAL_REACHED as u64,
        ),
        ("MODE_HOLD", GuidanceCommand::MODE_HOLD as u64),
    ];
    for (n, v) in want {
        assert!(
            c.iter()
                .any(|(t, cn, cv)| t == "uint8" && cn == n && cv.parse::<u64>().unwrap() == v),
            "GuidanceCommand.{n}"
        );
    }
    let (_, c) = parse("PlanStatus");
    let want = [
        ("NONE", PlanStatus::NONE),
        ("UNKNOWN", PlanStatus::UNKNOWN),
        ("INVALID_INPUT", PlanStatus::INVALID_INPUT),
        ("START_OUTSIDE_MAP", PlanStatus::START_OUTSIDE_MAP),
        ("GOAL_OUTSIDE_MAP", PlanStatus::GOAL_OUTSIDE_MAP),
        ("START_OCCUPIED", PlanStatus::START_OCCUPIED),
        ("GOAL_OCCUPIED", PlanStatus::GOAL_OCCUPIED),
        ("TIMEOUT", PlanStatus::TIMEOUT),
        ("NO_VALID_PATH", PlanStatus::NO_VALID_PATH),
        ("CANCELED", PlanStatus::CANCELED),
    ];
    assert_eq!(c.len(), want.len());
    for (n, v) in want {
        assert!(
            c.iter()
                .any(|(t, cn, cv)| t == "uint16" && cn == n && cv.parse::<u16>().unwrap() == v),
            "PlanStatus.{n}"
        );
    }
    let (_, c) = parse("MpcStatus");
    assert_eq!(c.len(), 5);
    let (_, c) = parse("BridgeStatus");
    let want = [
        ("LINK_WAITING", BridgeStatus::LINK_WAITING),
        ("LINK_UP", BridgeStatus::LINK_UP),
        ("LINK_LOST", BridgeStatus::LINK_LOST),
    ];
    assert_eq!(c.len(), want.len());
    for (n, v) in want {
        assert!(
            c.iter()
                .any(|(t, cn, cv)| t == "uint8" && cn == n && cv.parse::<u8>().unwrap() == v),
            "BridgeStatus.{n}"
        );
    }
}
