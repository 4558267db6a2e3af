//! A pass over the URDF's XML before `urdf_rs` reads it, for errors that name where they are:
//! XML that is not well-formed (with its line and column, and the element a truncated file
//! leaves open), collision and visual elements without `<geometry>`, and geometry elements that
//! are none of box, cylinder, sphere, mesh, capsule (each naming its link and element).

use crate::error::{Error, Result};
use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

/// The geometry elements the robot model represents.
pub const KNOWN_GEOMETRY: [&str; 5] = ["box", "cylinder", "sphere", "mesh", "capsule"];

/// `line L, column C` (1-based, columns in characters) of byte `offset` of `text`.
fn position(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    // A byte offset inside a multi-byte character is taken at that character's start.
    let offset = (0..=offset)
        .rev()
        .find(|&o| text.is_char_boundary(o))
        .unwrap_or(0);
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}")
}

fn syntax(text: &str, offset: u64, what: impl std::fmt::Display) -> Error {
    Error::UrdfSyntax {
        message: format!(
            "{}: {what}",
            position(text, usize::try_from(offset).unwrap_or(usize::MAX))
        ),
    }
}

fn name_attribute(e: &BytesStart<'_>) -> Option<String> {
    let a = e.try_get_attribute("name").ok()??;
    a.unescape_value().ok().map(|v| v.into_owned())
}

/// An element open on the reader's stack, with what the checks need of it.
struct Open {
    tag: String,
    offset: u64,
    /// For `<collision>` / `<visual>`: its name or `collision[i]`, and whether it holds a
    /// `<geometry>`.
    shape: Option<(String, bool)>,
}

/// Checks the URDF's XML: well-formed, every `<collision>` and `<visual>` with a `<geometry>`,
/// every `<geometry>` holding a known geometry element.
///
/// # Errors
/// [`Error::UrdfSyntax`] with the line and column, [`Error::InvalidGeometry`] for a missing
/// `<geometry>`, [`Error::UnsupportedGeometry`] for an unknown geometry element.
pub fn check(text: &str) -> Result<()> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut stack: Vec<Open> = Vec::new();
    let mut link = String::from("?");
    // Per link: how many collision and visual elements came before, for unnamed ones.
    let mut counts = [0usize; 2];
    let mut seen_root = false;
    loop {
        let before = reader.buffer_position();
        let event = reader
            .read_event()
            .map_err(|e| syntax(text, reader.error_position(), e))?;
        let (e, empty) = match event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                if let Some(open) = stack.pop()
                    && let Some((element, false)) = open.shape
                {
                    return Err(missing_geometry(&link, &open.tag, element));
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        if stack.is_empty() {
            if seen_root {
                return Err(syntax(
                    text,
                    before,
                    format!("a second top-level element <{tag}> after <robot>"),
                ));
            }
            seen_root = true;
        }
        let parent = stack.last().map(|o| o.tag.as_str());
        let mut shape = None;
        match (parent, tag.as_str()) {
            (Some("robot"), "link") => {
                link = name_attribute(&e).unwrap_or_else(|| "?".into());
                counts = [0, 0];
            }
            (Some("link"), kind @ ("collision" | "visual")) => {
                let i = usize::from(kind == "visual");
                let element =
                    name_attribute(&e).unwrap_or_else(|| format!("{kind}[{}]", counts[i]));
                counts[i] += 1;
                if empty {
                    return Err(missing_geometry(&link, kind, element));
                }
                shape = Some((element, false));
            }
            (Some("geometry"), g) if !KNOWN_GEOMETRY.contains(&g) => {
                return Err(Error::UnsupportedGeometry {
                    link,
                    element: format!("<{g}>"),
                    reason: format!(
                        "geometry element <{g}> is not one of box, cylinder, sphere, mesh, capsule"
                    ),
                });
            }
            _ => {}
        }
        if tag == "geometry"
            && let Some(Open {
                shape: Some((_, has)),
                ..
            }) = stack.last_mut()
        {
            *has = true;
        }
        if !empty {
            stack.push(Open {
                tag,
                offset: before,
                shape,
            });
        }
    }
    if let Some(open) = stack.last() {
        return Err(syntax(
            text,
            text.len() as u64,
            format!(
                "unexpected end of file: <{}> (opened at {}) is not closed",
                open.tag,
                position(text, usize::try_from(open.offset).unwrap_or(usize::MAX))
            ),
        ));
    }
    if !seen_root {
        return Err(syntax(text, 0, "no XML element (expected <robot>)"));
    }
    Ok(())
}

fn missing_geometry(link: &str, kind: &str, element: String) -> Error {
    Error::InvalidGeometry {
        link: link.to_owned(),
        element,
        reason: format!("<{kind}> has no <geometry>"),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const HEAD: &str = "<?xml version=\"1.0\"?>\n<robot name=\"r\">\n";

    fn message(e: Error) -> String {
        e.to_string()
    }

    #[test]
    fn positions_count_lines_and_characters() {
        let t = "ab\ncdé\nf";
        assert_eq!(position(t, 0), "line 1, column 1");
        assert_eq!(position(t, 3), "line 2, column 1");
        assert_eq!(position(t, 7), "line 2, column 4");
        // Inside é (bytes 5..7): its start.
        assert_eq!(position(t, 6), "line 2, column 3");
        assert_eq!(position(t, 100), "line 3, column 2");
    }

    #[test]
    fn a_truncated_file_names_the_open_element_and_where_it_opened() {
        let t = format!(
            "{HEAD}  <link name=\"a\"/>\n  <joint name=\"j\" type=\"fixed\"><parent link=\"a\"/>"
        );
        let m = message(check(&t).unwrap_err());
        assert!(
            m.contains(
                "unexpected end of file: <joint> (opened at line 4, column 3) is not closed"
            ),
            "{m}"
        );
        assert!(m.contains("well-formed: line 4, column 50: "), "{m}");
    }

    #[test]
    fn a_bad_closing_tag_is_placed() {
        let t = format!("{HEAD}  <link name=\"a\">\n  </joint>\n</robot>\n");
        let m = message(check(&t).unwrap_err());
        assert!(
            m.starts_with("URDF is not well-formed: line 4, column"),
            "{m}"
        );
        assert!(m.contains("joint") && m.contains("link"), "{m}");
    }

    #[test]
    fn not_xml_is_no_element() {
        let m = message(check("just some text\n").unwrap_err());
        assert!(m.contains("no XML element (expected <robot>)"), "{m}");
    }

    #[test]
    fn collision_and_visual_without_geometry_name_link_and_element() {
        let t =
            format!("{HEAD}<link name=\"arm\"><collision name=\"c\"></collision></link></robot>");
        match check(&t) {
            Err(Error::InvalidGeometry {
                link,
                element,
                reason,
            }) => {
                assert_eq!((link.as_str(), element.as_str()), ("arm", "c"));
                assert_eq!(reason, "<collision> has no <geometry>");
            }
            r => panic!("{r:?}"),
        }
        let t = format!(
            "{HEAD}<link name=\"arm\"><visual><geometry><box size=\"1 1 1\"/></geometry></visual><visual/></link></robot>"
        );
        match check(&t) {
            Err(Error::InvalidGeometry { link, element, .. }) => {
                assert_eq!((link.as_str(), element.as_str()), ("arm", "visual[1]"));
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn unknown_geometry_names_its_link() {
        let t = format!(
            "{HEAD}<link name=\"a\"/><link name=\"b\"><collision><geometry><cone r=\"1\"/></geometry></collision></link></robot>"
        );
        match check(&t) {
            Err(Error::UnsupportedGeometry { link, element, .. }) => {
                assert_eq!((link.as_str(), element.as_str()), ("b", "<cone>"));
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn a_good_urdf_passes() {
        let t = format!(
            "{HEAD}<!-- c --><link name=\"a\"><collision><origin xyz=\"0 0 0\"/><geometry>\n<!-- x --><sphere radius=\"1\"/></geometry></collision></link></robot>\n"
        );
        check(&t).unwrap();
    }
}
