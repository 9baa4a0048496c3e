//! Checks `protocol/README.md` against the codec: every field row of the wire specification
//! (offset, type, name) is written into a payload by hand and must decode to that field.
//! A spec that drifts from the code fails here.

mod common;

use serde_json::Value;
use wmr_protocol::*;

struct Row {
    offset: usize,
    ty: String,
    field: String,
}

struct Section {
    name: String,
    kind: u8,
    len: usize,
    rows: Vec<Row>,
}

fn parse_spec() -> Vec<Section> {
    let text = include_str!("../README.md");
    let mut out: Vec<Section> = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("### `") {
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
            out.push(Section {
                name: name.to_string(),
                kind,
                len,
                rows: Vec::new(),
            });
            continue;
        }
        let Some(section) = out.last_mut() else {
            continue;
        };
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 5 {
            continue;
        }
        let Ok(offset) = cells[1].parse::<usize>() else {
            continue;
        };
        section.rows.push(Row {
            offset,
            ty: cells[2].trim_matches('`').to_string(),
            field: cells[3].trim_matches('`').to_string(),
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

#[test]
fn readme_offsets_match_the_codec() {
    let spec = parse_spec();
    assert_eq!(
        spec.len(),
        MessageKind::ALL.len(),
        "one spec section per message kind"
    );
    for s in &spec {
        let kind = MessageKind::from_byte(s.kind).unwrap();
        assert_eq!(kind.name(), s.name);
        assert_eq!(HEADER_LEN + kind.body_len(), s.len, "{}: length", s.name);
        let zero = {
            let mut b = encode(&TorqueCommand::default());
            b.truncate(HEADER_LEN);
            b[6] = s.kind;
            b.resize(s.len, 0);
            b
        };
        let mut covered = 0;
        for (i, row) in s.rows.iter().enumerate() {
            let mut bytes = zero.clone();
            let marker = i as u64 + 1;
            let (width, expect): (usize, Value) = match row.ty.as_str() {
                "u64" => {
                    bytes[row.offset..row.offset + 8]
                        .copy_from_slice(&(marker * 1000 + 7).to_le_bytes());
                    (8, Value::from(marker * 1000 + 7))
                }
                "u32" => {
                    // Variant 1 is a valid value of every enum and any bitmask.
                    bytes[row.offset..row.offset + 4].copy_from_slice(&1u32.to_le_bytes());
                    (4, Value::Null)
                }
                "f64" => {
                    let v = marker as f64 + 0.5;
                    bytes[row.offset..row.offset + 8].copy_from_slice(&v.to_le_bytes());
                    (8, Value::from(v))
                }
                other => panic!("{}: unknown type {other}", s.name),
            };
            covered += width;
            let got = decode_json(&bytes);
            let value = find(&got, &row.field)
                .unwrap_or_else(|| panic!("{}: no field {}", s.name, row.field));
            match (&expect, value) {
                (Value::Null, Value::String(_)) => {
                    assert_ne!(
                        find(&decode_json(&zero), &row.field),
                        Some(value),
                        "{}.{}",
                        s.name,
                        row.field
                    )
                }
                (Value::Null, v) => assert_eq!(v, &Value::from(1), "{}.{}", s.name, row.field),
                (e, v) => assert_eq!(v, e, "{}.{} at offset {}", s.name, row.field, row.offset),
            }
        }
        assert_eq!(
            HEADER_LEN + covered,
            s.len,
            "{}: rows cover the whole body",
            s.name
        );
    }
}
