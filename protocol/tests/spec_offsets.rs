//! Checks `protocol/README.md` against the code, table by table, so a spec that drifts from
//! the code fails here:
//!
//! - the header table (field offsets and sizes, the schema version) and the kind table (kind
//!   byte, name, total length of every message);
//! - every message's field table: each row (offset, type, name) is written into a payload by
//!   hand and must decode to that field, and the rows cover the whole body;
//! - every enum table: each value decodes to the variant named, and the next value is refused;
//! - every bitmask table: the bits named are exactly the defined bits;
//! - the `[limits]` table: one row per `Limits` field, with its default.

mod common;

use std::collections::BTreeMap;

use serde_json::Value;
use wmr_protocol::codec::SCHEMA_VERSION;
use wmr_protocol::*;

const SPEC: &str = include_str!("../README.md");

/// A markdown table's body rows (header and separator rows dropped), cells trimmed.
type Table = Vec<Vec<String>>;

/// Every heading (text without the `#`s) with the tables under it, in order.
fn headings() -> Vec<(String, Vec<Table>)> {
    let mut out: Vec<(String, Vec<Table>)> = Vec::new();
    let mut in_table = false;
    for line in SPEC.lines() {
        if line.starts_with('#') {
            out.push((line.trim_start_matches('#').trim().to_string(), Vec::new()));
            in_table = false;
            continue;
        }
        let Some((_, tables)) = out.last_mut() else {
            continue;
        };
        let t = line.trim();
        if !t.starts_with('|') {
            in_table = false;
            continue;
        }
        let cells: Vec<String> = t
            .trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect();
        if !in_table {
            in_table = true;
            tables.push(Vec::new()); // this line is the header row
            continue;
        }
        if cells.iter().all(|c| c.chars().all(|ch| "-: ".contains(ch))) {
            continue; // separator row
        }
        tables.last_mut().unwrap().push(cells);
    }
    out
}

/// The `n`th table under the heading `name` (exact).
fn nth_table(name: &str, n: usize) -> Table {
    let all = headings();
    let (_, tables) = all
        .iter()
        .find(|(h, _)| h == name)
        .unwrap_or_else(|| panic!("README has no heading {name:?}"));
    tables
        .get(n)
        .unwrap_or_else(|| panic!("{name}: no table {n}"))
        .clone()
}

/// The first table under the heading `name`.
fn table(name: &str) -> Table {
    nth_table(name, 0)
}

fn unquote(s: &str) -> &str {
    s.trim_matches('`')
}

struct Section {
    name: String,
    kind: u8,
    len: usize,
    /// (offset, type, field)
    rows: Vec<(usize, String, String)>,
}

/// The message sections: headings "`Name` (kind K, N bytes) — ...".
fn message_sections() -> Vec<Section> {
    let mut out = Vec::new();
    for (heading, tables) in headings() {
        let Some(rest) = heading.strip_prefix('`') else {
            continue;
        };
        let Some((name, tail)) = rest.split_once('`') else {
            continue;
        };
        let Some(kind) = tail.split("kind ").nth(1) else {
            continue;
        };
        let kind: u8 = kind.split(',').next().unwrap().trim().parse().unwrap();
        let len: usize = tail
            .split(", ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let rows = tables
            .first()
            .unwrap_or_else(|| panic!("{name}: no field table"))
            .iter()
            .filter_map(|c| {
                let offset = c[0].parse::<usize>().ok()?;
                Some((
                    offset,
                    unquote(&c[1]).to_string(),
                    unquote(&c[2]).to_string(),
                ))
            })
            .collect();
        out.push(Section {
            name: name.to_string(),
            kind,
            len,
            rows,
        });
    }
    out
}

fn decode_json(bytes: &[u8]) -> Value {
    common::decode_as_json(bytes).expect("a payload laid out by the spec decodes")
}

fn find<'a>(v: &'a Value, field: &str) -> Option<&'a Value> {
    v.get(field)
        .or_else(|| v.get("counters").and_then(|c| c.get(field)))
}

/// A payload of `kind` with an all-zero body of `len` total bytes.
fn zero_payload(kind: u8, len: usize) -> Vec<u8> {
    let mut b = encode(&TorqueCommand::default());
    b.truncate(HEADER_LEN);
    b[6] = kind;
    b.resize(len, 0);
    b
}

#[test]
fn readme_header_and_kind_tables_match_the_codec() {
    let header = table("Header (8 bytes, every payload)");
    let want = [
        ("magic", 0, 4),
        ("version", 4, 2),
        ("kind", 6, 1),
        ("flags", 7, 1),
    ];
    assert_eq!(header.len(), want.len());
    for (row, (field, offset, size)) in header.iter().zip(want) {
        assert_eq!(row[3], field);
        assert_eq!(row[0].parse::<usize>().unwrap(), offset, "{field}");
        assert_eq!(row[1].parse::<usize>().unwrap(), size, "{field}");
    }
    assert_eq!(HEADER_LEN, 8);
    assert!(
        header[1][4].contains(&format!("`{SCHEMA_VERSION}`")),
        "version row names {SCHEMA_VERSION}: {:?}",
        header[1]
    );
    assert!(SPEC.starts_with(&format!(
        "# wmr-slip wire protocol, schema version {SCHEMA_VERSION}\n"
    )));

    let kinds = nth_table("Header (8 bytes, every payload)", 1);
    assert_eq!(kinds.len(), MessageKind::ALL.len(), "one row per kind");
    for (row, kind) in kinds.iter().zip(MessageKind::ALL) {
        assert_eq!(row[0].parse::<u8>().unwrap(), kind as u8);
        assert_eq!(unquote(&row[1]), kind.name());
        assert_eq!(
            row[2].parse::<usize>().unwrap(),
            HEADER_LEN + kind.body_len(),
            "{}: total length",
            kind.name()
        );
    }
}

#[test]
fn readme_offsets_match_the_codec() {
    let spec = message_sections();
    assert_eq!(
        spec.len(),
        MessageKind::ALL.len(),
        "one spec section per message kind"
    );
    for s in &spec {
        let kind = MessageKind::from_byte(s.kind).unwrap();
        assert_eq!(kind.name(), s.name);
        assert_eq!(HEADER_LEN + kind.body_len(), s.len, "{}: length", s.name);
        let zero = zero_payload(s.kind, s.len);
        let mut next_offset = HEADER_LEN;
        for (i, (offset, ty, field)) in s.rows.iter().enumerate() {
            assert_eq!(
                *offset, next_offset,
                "{}.{field}: rows in order, no gap",
                s.name
            );
            let mut bytes = zero.clone();
            let marker = i as u64 + 1;
            let (width, expect): (usize, Value) = match ty.as_str() {
                "u64" => {
                    bytes[*offset..offset + 8].copy_from_slice(&(marker * 1000 + 7).to_le_bytes());
                    (8, Value::from(marker * 1000 + 7))
                }
                "u32" => {
                    // Value 1 is a valid value of every enum and any bitmask.
                    bytes[*offset..offset + 4].copy_from_slice(&1u32.to_le_bytes());
                    (4, Value::Null)
                }
                "f64" => {
                    let v = marker as f64 + 0.5;
                    bytes[*offset..offset + 8].copy_from_slice(&v.to_le_bytes());
                    (8, Value::from(v))
                }
                other => panic!("{}: unknown type {other}", s.name),
            };
            next_offset += width;
            let got = decode_json(&bytes);
            let value = find(&got, field).unwrap_or_else(|| panic!("{}: no field {field}", s.name));
            match (&expect, value) {
                (Value::Null, Value::String(_)) => {
                    assert_ne!(
                        find(&decode_json(&zero), field),
                        Some(value),
                        "{}.{field}",
                        s.name
                    )
                }
                (Value::Null, v) => assert_eq!(v, &Value::from(1), "{}.{field}", s.name),
                (e, v) => assert_eq!(v, e, "{}.{field} at offset {offset}", s.name),
            }
        }
        assert_eq!(next_offset, s.len, "{}: rows cover the whole body", s.name);
        // Every field of the message has its row.
        let zero_json = decode_json(&zero);
        let mut fields: Vec<String> = Vec::new();
        for (k, v) in zero_json.as_object().unwrap() {
            match v.as_object() {
                Some(inner) => fields.extend(inner.keys().cloned()),
                None => fields.push(k.clone()),
            }
        }
        let mut rows: Vec<String> = s.rows.iter().map(|r| r.2.clone()).collect();
        fields.sort();
        rows.sort();
        assert_eq!(rows, fields, "{}: one row per field", s.name);
    }
}

/// Where an enum lives in some payload: (kind, total length, offset, field).
fn enum_slot(name: &str) -> (MessageKind, usize, &'static str) {
    match name {
        "ControllerMode" => (MessageKind::TorqueCommand, 44, "mode"),
        "CommandKind" => (MessageKind::TorqueCommand, 48, "kind"),
        "ModeReason" => (MessageKind::ControllerStatus, 28, "reason"),
        other => panic!("no slot for enum {other}"),
    }
}

#[test]
fn readme_enum_tables_match_the_codec() {
    for name in ["ControllerMode", "ModeReason", "CommandKind"] {
        let rows = table(&format!("`{name}`"));
        let (kind, offset, field) = enum_slot(name);
        let len = HEADER_LEN + kind.body_len();
        for (i, row) in rows.iter().enumerate() {
            let value: u32 = row[0].parse().unwrap();
            assert_eq!(value as usize, i, "{name}: values in order from 0");
            let mut b = zero_payload(kind as u8, len);
            b[offset..offset + 4].copy_from_slice(&value.to_le_bytes());
            let got = decode_json(&b);
            assert_eq!(got[field], Value::from(unquote(&row[1])), "{name} {value}");
        }
        let mut b = zero_payload(kind as u8, len);
        b[offset..offset + 4].copy_from_slice(&(rows.len() as u32).to_le_bytes());
        assert!(
            matches!(
                common::decode_as_json(&b),
                Err(DecodeError::Malformed { .. })
            ),
            "{name}: no variant beyond the table"
        );
    }
    let names: Vec<String> = table("Command kinds")
        .iter()
        .map(|r| unquote(&r[1]).to_string())
        .collect();
    let want: Vec<&str> = CommandKind::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(names, want);
}

#[test]
fn readme_bit_tables_match_the_code() {
    let defined: [(&str, BTreeMap<&str, u32>, u32); 4] = [
        (
            "`sensor_valid` bits",
            BTreeMap::from([
                ("ENCODERS", sensor_valid::ENCODERS),
                ("YAW_RATE", sensor_valid::YAW_RATE),
                ("POSITION", sensor_valid::POSITION),
                ("HEADING", sensor_valid::HEADING),
                ("GROUND_SPEED", sensor_valid::GROUND_SPEED),
                ("MEASURED_TORQUE", sensor_valid::MEASURED_TORQUE),
            ]),
            sensor_valid::ALL,
        ),
        (
            "`saturation` bits",
            BTreeMap::from([("LEFT", saturation::LEFT), ("RIGHT", saturation::RIGHT)]),
            saturation::ALL,
        ),
        (
            "`wheel_speed_limit` bits",
            BTreeMap::from([
                ("LEFT", wheel_speed_limit::LEFT),
                ("RIGHT", wheel_speed_limit::RIGHT),
            ]),
            wheel_speed_limit::ALL,
        ),
        (
            "`slip_flags` bits",
            BTreeMap::from([
                ("HELD_LEFT", slip_flags::HELD_LEFT),
                ("HELD_RIGHT", slip_flags::HELD_RIGHT),
                ("NO_OBSERVER", slip_flags::NO_OBSERVER),
                ("TRACTION_LEFT", slip_flags::TRACTION_LEFT),
                ("TRACTION_RIGHT", slip_flags::TRACTION_RIGHT),
                ("SPIN_LEFT", slip_flags::SPIN_LEFT),
                ("SPIN_RIGHT", slip_flags::SPIN_RIGHT),
            ]),
            slip_flags::ALL,
        ),
    ];
    for (heading, consts, all) in defined {
        let rows = table(heading);
        assert_eq!(rows.len(), consts.len(), "{heading}: one row per bit");
        let mut union = 0;
        for row in &rows {
            let bit: u32 = row[0].parse().unwrap();
            let name = unquote(&row[1]);
            assert_eq!(consts.get(name), Some(&(1 << bit)), "{heading}: {name}");
            union |= 1 << bit;
        }
        assert_eq!(union, all, "{heading}: ALL is every bit listed");
    }
    assert_eq!(sensor_valid::RESERVED, !sensor_valid::ALL);
    assert_eq!(saturation::RESERVED, !saturation::ALL);
    assert_eq!(wheel_speed_limit::RESERVED, !wheel_speed_limit::ALL);
    assert_eq!(slip_flags::RESERVED, !slip_flags::ALL);
}

#[test]
fn readme_limits_table_is_the_limits_struct() {
    let defaults = serde_json::to_value(Limits::default()).unwrap();
    let defaults = defaults.as_object().unwrap();
    let rows: Vec<(String, f64)> = table("Limits")
        .iter()
        .filter_map(|r| {
            let key = unquote(&r[0]).strip_prefix("limits.")?.to_string();
            Some((key, r[1].parse().unwrap()))
        })
        .collect();
    assert_eq!(rows.len(), defaults.len(), "one row per Limits field");
    for (key, value) in rows {
        let want = defaults
            .get(&key)
            .unwrap_or_else(|| panic!("limits.{key} is not a Limits field"));
        assert_eq!(want.as_f64(), Some(value), "limits.{key} default");
    }
}
