//! The commented TOML of a configuration's defaults, made from its declarations: each
//! section's description above its `[table]`, each key's above the key, its unit and range
//! beside the value.

use crate::{join, Declaration, Params};

/// The whole default configuration of `T` as a commented TOML document, `header` (plain
/// lines) first.
pub fn toml_document<T: Params>(header: &str) -> String {
    let value = toml::Value::try_from(T::default()).expect("a Params default serializes to TOML");
    let mut out = String::new();
    comment(&mut out, header);
    comment(&mut out, T::DOC);
    let empty = toml::Table::new();
    write_section(
        &mut out,
        "",
        "",
        &T::declarations(),
        value.as_table().unwrap_or(&empty),
    );
    out
}

fn comment(out: &mut String, text: &str) {
    for line in text.lines() {
        if line.is_empty() {
            out.push_str("#\n");
        } else {
            out.push_str("# ");
            out.push_str(line);
            out.push('\n');
        }
    }
}

/// `[unit] ∈ range`, or empty.
pub(crate) fn annotation(d: &Declaration) -> String {
    let mut a = String::new();
    if !d.unit.is_empty() {
        a.push_str(&format!("[{}]", d.unit));
    }
    if let Some(r) = &d.range {
        if !a.is_empty() {
            a.push(' ');
        }
        a.push_str(&format!("∈ {r}"));
    }
    a
}

fn write_section(
    out: &mut String,
    path: &str,
    doc: &str,
    declarations: &[Declaration],
    table: &toml::Table,
) {
    if !path.is_empty() {
        out.push('\n');
        comment(out, doc);
        out.push_str(&format!("[{path}]\n"));
    }
    for d in declarations.iter().filter(|d| d.section.is_none()) {
        comment(out, d.doc);
        let note = annotation(d);
        let note = if note.is_empty() {
            String::new()
        } else {
            format!("  # {note}")
        };
        match table.get(d.key) {
            Some(v) => out.push_str(&format!("{} = {v}{note}\n", d.key)),
            None => out.push_str(&format!("# {} = (unset by default){note}\n", d.key)),
        }
    }
    let empty = toml::Table::new();
    for d in declarations {
        if let Some(s) = &d.section {
            let sub = table
                .get(d.key)
                .and_then(|v| v.as_table())
                .unwrap_or(&empty);
            write_section(out, &join(path, d.key), s.doc, &(s.declarations)(), sub);
        }
    }
}
