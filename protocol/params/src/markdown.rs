//! The docs' parameter tables, made from the declarations: one table per section, a row per
//! key (type, default, unit, range, description).

use crate::toml_doc::annotation;
use crate::{join, Declaration, Params};

/// One Markdown table per section of `T`, under `###` headings named by the section's key.
pub fn markdown_tables<T: Params>() -> String {
    let value = toml::Value::try_from(T::default()).expect("a Params default serializes to TOML");
    let mut out = String::new();
    let empty = toml::Table::new();
    write_section(
        &mut out,
        "",
        T::DOC,
        &T::declarations(),
        value.as_table().unwrap_or(&empty),
    );
    out
}

fn cell(text: &str) -> String {
    text.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace('|', "\\|")
}

fn write_section(
    out: &mut String,
    path: &str,
    doc: &str,
    declarations: &[Declaration],
    table: &toml::Table,
) {
    let leaves: Vec<_> = declarations
        .iter()
        .filter(|d| d.section.is_none())
        .collect();
    if !leaves.is_empty() {
        if !path.is_empty() {
            out.push_str(&format!("### `[{path}]`\n\n"));
        }
        if !doc.is_empty() {
            out.push_str(&cell(doc));
            out.push_str("\n\n");
        }
        out.push_str("| key | type | default | unit, range | description |\n");
        out.push_str("|---|---|---|---|---|\n");
        for d in leaves {
            let default = match table.get(d.key) {
                Some(v) => format!("`{}`", cell(&v.to_string())),
                None => "unset".to_string(),
            };
            out.push_str(&format!(
                "| `{}` | `{}` | {} | {} | {} |\n",
                d.key,
                d.ty,
                default,
                cell(&annotation(d)),
                cell(d.doc)
            ));
        }
        out.push('\n');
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
