//! Generates the Rust types of the `fts_msgs` interface package from `fts_msgs/msg/*.msg`.
//!
//! The generator understands the ROS 2 `.msg` grammar the package uses: primitive fields,
//! `T[]`, `T[N]` and `T[<=N]` arrays, `string<=N`, nested types (`pkg/Type` or a type of this
//! package), constants (`TYPE NAME=VALUE`) and comments (which become doc comments). Anything it
//! does not understand is a build error naming the file and line.

use std::fmt::Write as _;
use std::path::Path;

struct Field {
    doc: Vec<String>,
    rust_type: String,
    name: String,
    attrs: Vec<String>,
}

struct Constant {
    doc: Vec<String>,
    rust_type: String,
    name: String,
    value: String,
}

fn primitive(t: &str) -> Option<&'static str> {
    Some(match t {
        "bool" => "bool",
        "byte" | "uint8" | "char" => "u8",
        "int8" => "i8",
        "int16" => "i16",
        "uint16" => "u16",
        "int32" => "i32",
        "uint32" => "u32",
        "int64" => "i64",
        "uint64" => "u64",
        "float32" => "f32",
        "float64" => "f64",
        "string" | "wstring" => "String",
        _ => return None,
    })
}

fn nested(t: &str) -> Result<String, String> {
    let (pkg, name) = match t.split_once('/') {
        Some((p, n)) => (p, n),
        None => ("fts_msgs", t),
    };
    if !name.chars().next().is_some_and(|c| c.is_ascii_uppercase()) {
        return Err(format!("unknown type '{t}'"));
    }
    Ok(match pkg {
        "fts_msgs" => name.to_string(),
        "std_msgs" | "geometry_msgs" | "builtin_interfaces" | "sensor_msgs" => {
            format!("crate::{pkg}::{name}")
        }
        other => return Err(format!("package '{other}' is not mirrored in Rust")),
    })
}

fn rust_ident(name: &str) -> String {
    match name {
        "type" | "match" | "ref" | "mod" | "move" | "loop" | "fn" | "struct" | "enum" | "use"
        | "impl" | "trait" | "where" | "self" | "super" | "crate" | "box" | "in" => {
            format!("r#{name}")
        }
        _ => name.to_string(),
    }
}

/// Struct doc, fields and constants of one `.msg` file.
type Parsed = (Vec<String>, Vec<Field>, Vec<Constant>);

fn parse(path: &Path) -> Result<Parsed, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut header_doc = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    let mut seen_decl = false;
    for (lineno, raw) in text.lines().enumerate() {
        let at = |m: String| format!("{}:{}: {m}", path.display(), lineno + 1);
        let (code, comment) = match raw.find('#') {
            Some(i) => (
                &raw[..i],
                Some(raw[i + 1..].trim_start_matches(' ').trim_end()),
            ),
            None => (raw, None),
        };
        let code = code.trim();
        if code.is_empty() {
            match comment {
                Some(c) => pending.push(c.to_string()),
                None => {
                    if !seen_decl && !pending.is_empty() {
                        header_doc.append(&mut pending);
                    }
                    pending.clear();
                }
            }
            continue;
        }
        seen_decl = true;
        let mut doc = std::mem::take(&mut pending);
        if let Some(c) = comment {
            doc.push(c.to_string());
        }
        let mut parts = code.splitn(2, char::is_whitespace);
        let ty = parts.next().ok_or_else(|| at("missing type".into()))?;
        let rest = parts
            .next()
            .ok_or_else(|| at("missing field name".into()))?
            .trim();
        if let Some((name, value)) = rest.split_once('=') {
            let base = primitive(ty)
                .ok_or_else(|| at(format!("constant of non-primitive type '{ty}'")))?;
            let value = value.trim();
            let value = if base == "String" {
                return Err(at("string constants are not supported".into()));
            } else {
                value.to_string()
            };
            constants.push(Constant {
                doc,
                rust_type: base.to_string(),
                name: name.trim().to_string(),
                value,
            });
            continue;
        }
        let mut words = rest.split_whitespace();
        let name = words
            .next()
            .ok_or_else(|| at("missing field name".into()))?;
        if words.next().is_some() {
            return Err(at("default values are not supported".into()));
        }
        if !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            return Err(at(format!("field name '{name}' is not snake_case")));
        }
        // Array suffix.
        let (base, array) = match ty.find('[') {
            Some(i) => {
                let inner = ty[i + 1..]
                    .strip_suffix(']')
                    .ok_or_else(|| at(format!("bad array type '{ty}'")))?;
                (&ty[..i], Some(inner))
            }
            None => (ty, None),
        };
        let base = base.split("<=").next().unwrap_or(base); // bounded strings
        let elem = match primitive(base) {
            Some(p) => p.to_string(),
            None => nested(base).map_err(at)?,
        };
        let mut attrs = Vec::new();
        let rust_type = match array {
            None => elem,
            Some(a) if a.is_empty() || a.starts_with("<=") => {
                if elem == "u8" {
                    attrs.push("#[serde(with = \"serde_bytes\")]".to_string());
                }
                format!("Vec<{elem}>")
            }
            Some(n) => {
                let n: usize = n
                    .parse()
                    .map_err(|_| at(format!("bad array size in '{ty}'")))?;
                if n > 32 {
                    attrs.push("#[serde(with = \"crate::serde_array\")]".to_string());
                }
                format!("[{elem}; {n}]")
            }
        };
        fields.push(Field {
            doc,
            rust_type,
            name: name.to_string(),
            attrs,
        });
    }
    if !seen_decl {
        header_doc.append(&mut pending);
    }
    Ok((header_doc, fields, constants))
}

fn doc_lines(out: &mut String, indent: &str, doc: &[String]) {
    for line in doc {
        let _ = writeln!(out, "{indent}/// {line}");
    }
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fts_msgs/msg");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<_> = match std::fs::read_dir(&dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "msg"))
            .collect(),
        Err(e) => panic!("cannot read {}: {e}", dir.display()),
    };
    files.sort();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "// Generated by msgs/build.rs from msgs/fts_msgs/msg/*.msg. Do not edit."
    );
    let _ = writeln!(out, "use serde::{{Deserialize, Serialize}};\n");
    let mut names = Vec::new();
    for path in &files {
        println!("cargo:rerun-if-changed={}", path.display());
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default()
            .to_string();
        let (doc, fields, constants) = match parse(path) {
            Ok(v) => v,
            Err(e) => panic!("{e}"),
        };
        doc_lines(&mut out, "", &doc);
        let _ = writeln!(
            out,
            "///\n/// Generated from `msgs/fts_msgs/msg/{name}.msg`."
        );
        let all_defaultable = fields
            .iter()
            .all(|f| !f.rust_type.starts_with('[') || f.attrs.is_empty());
        let derive_default = if all_defaultable { ", Default" } else { "" };
        let _ = writeln!(
            out,
            "#[derive(Clone, Debug, PartialEq, Serialize, Deserialize{derive_default})]"
        );
        let _ = writeln!(out, "pub struct {name} {{");
        for f in &fields {
            doc_lines(&mut out, "    ", &f.doc);
            for a in &f.attrs {
                let _ = writeln!(out, "    {a}");
            }
            let _ = writeln!(out, "    pub {}: {},", rust_ident(&f.name), f.rust_type);
        }
        let _ = writeln!(out, "}}\n");
        if !constants.is_empty() {
            let _ = writeln!(out, "impl {name} {{");
            for c in &constants {
                doc_lines(&mut out, "    ", &c.doc);
                let _ = writeln!(
                    out,
                    "    pub const {}: {} = {};",
                    c.name, c.rust_type, c.value
                );
            }
            let _ = writeln!(out, "}}\n");
        }
        // Field list, for tests and tools that compare against the .msg files.
        let _ = writeln!(out, "impl {name} {{");
        let _ = writeln!(
            out,
            "    /// `(Rust type, field name)` of every field, in `.msg` order."
        );
        let _ = write!(
            out,
            "    pub const FIELDS: &'static [(&'static str, &'static str)] = &["
        );
        for f in &fields {
            let _ = write!(out, "({:?}, {:?}), ", f.rust_type, f.name);
        }
        let _ = writeln!(out, "];\n}}\n");
        names.push(name);
    }
    let _ = writeln!(
        out,
        "crate::ros_message!(\"fts_msgs\", {});",
        names.join(", ")
    );
    let _ = writeln!(
        out,
        "\n/// Names of every generated message, in file order."
    );
    let _ = writeln!(
        out,
        "pub const MESSAGE_NAMES: &[&str] = &[{}];",
        names
            .iter()
            .map(|n| format!("{n:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let out_dir = std::env::var("OUT_DIR").unwrap_or_else(|_| panic!("OUT_DIR not set"));
    let dest = Path::new(&out_dir).join("fts_msgs_generated.rs");
    if let Err(e) = std::fs::write(&dest, out) {
        panic!("cannot write {}: {e}", dest.display());
    }
}
