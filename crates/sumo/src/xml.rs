//! Small XML helpers: escaping for the hand-written output, and reading with
//! `roxmltree` with errors that name the file, the line and the element.

use crate::error::{Result, SumoError};

/// `s` escaped for an XML attribute value or text (`& < > " '`).
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// `s` made safe inside an XML comment (no `--`, no trailing `-`).
pub fn comment(s: &str) -> String {
    let mut t = s.replace("--", "- -");
    while t.contains("--") {
        t = t.replace("--", "- -");
    }
    if t.ends_with('-') {
        t.push(' ');
    }
    t
}

/// A number as SUMO reads it: the shortest text that round-trips (`450`, `0.1`, `2.5`).
pub fn num(x: f64) -> String {
    if x == x.trunc() && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        format!("{x}")
    }
}

/// A parsed XML file: the document and its name for error messages.
pub struct XmlFile<'a> {
    /// The file's name as given (for messages).
    pub name: String,
    /// The document.
    pub doc: roxmltree::Document<'a>,
    /// Byte offset of the start of each line after the first (for [`El::line`]:
    /// roxmltree's `text_pos_at` scans the text from its start, once per call).
    line_starts: Vec<usize>,
}

impl XmlFile<'_> {
    /// 1-based line of byte offset `pos`.
    pub fn line_of(&self, pos: usize) -> u32 {
        (self.line_starts.partition_point(|&s| s <= pos) + 1) as u32
    }
}

/// Parses `text` (the contents of `name`); a file that is not well-formed XML is an
/// error with the line and column.
pub fn parse<'a>(name: &str, text: &'a str) -> Result<XmlFile<'a>> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..roxmltree::ParsingOptions::default()
    };
    match roxmltree::Document::parse_with_options(text, opts) {
        Ok(doc) => Ok(XmlFile {
            name: name.to_string(),
            doc,
            line_starts: text
                .bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i + 1)
                .collect(),
        }),
        Err(e) => {
            let p = e.pos();
            Err(SumoError::Xml {
                file: name.to_string(),
                line: p.row,
                column: p.col,
                message: e.to_string(),
            })
        }
    }
}

/// One element being read, with what an error needs to name it.
#[derive(Clone, Copy)]
pub struct El<'a, 'input> {
    /// The element.
    pub node: roxmltree::Node<'a, 'input>,
    file: &'a XmlFile<'input>,
}

impl<'a, 'input> El<'a, 'input> {
    /// Wraps an element node of `file`.
    pub fn new(file: &'a XmlFile<'input>, node: roxmltree::Node<'a, 'input>) -> Self {
        El { node, file }
    }
    /// The element's tag name.
    pub fn tag(&self) -> &'a str {
        self.node.tag_name().name()
    }
    /// 1-based line of the element's start.
    pub fn line(&self) -> u32 {
        self.file.line_of(self.node.range().start)
    }
    /// `tag id="…"` for messages.
    pub fn label(&self) -> String {
        match self.node.attribute("id") {
            Some(id) => format!("{} id=\"{}\"", self.tag(), id),
            None => self.tag().to_string(),
        }
    }
    /// Element children.
    pub fn children(&self) -> impl Iterator<Item = El<'a, 'input>> + 'a {
        let file = self.file;
        self.node
            .children()
            .filter(|n| n.is_element())
            .map(move |n| El::new(file, n))
    }
    /// An [`SumoError::Invalid`] about this element.
    pub fn invalid(&self, message: impl Into<String>) -> SumoError {
        SumoError::Invalid {
            file: self.file.name.clone(),
            line: self.line(),
            element: self.label(),
            message: message.into(),
        }
    }
    /// An [`SumoError::Unsupported`] about this element.
    pub fn unsupported(&self, message: impl Into<String>) -> SumoError {
        SumoError::Unsupported {
            file: self.file.name.clone(),
            line: self.line(),
            element: self.label(),
            message: message.into(),
        }
    }
    /// An optional attribute.
    pub fn opt(&self, name: &str) -> Option<&'a str> {
        self.node.attribute(name)
    }
    /// A required attribute.
    pub fn req(&self, name: &str) -> Result<&'a str> {
        self.opt(name)
            .ok_or_else(|| self.invalid(format!("missing attribute `{name}`")))
    }
    /// An optional finite number.
    pub fn opt_f64(&self, name: &str) -> Result<Option<f64>> {
        match self.opt(name) {
            None => Ok(None),
            Some(s) => match s.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(self.invalid(format!("`{name}=\"{s}\"` is not a finite number"))),
            },
        }
    }
    /// A required finite number.
    pub fn req_f64(&self, name: &str) -> Result<f64> {
        self.opt_f64(name)?
            .ok_or_else(|| self.invalid(format!("missing attribute `{name}`")))
    }
    /// An optional non-negative integer.
    pub fn opt_u32(&self, name: &str) -> Result<Option<u32>> {
        match self.opt(name) {
            None => Ok(None),
            Some(s) => s.trim().parse::<u32>().map(Some).map_err(|_| {
                self.invalid(format!("`{name}=\"{s}\"` is not a non-negative integer"))
            }),
        }
    }
    /// An optional integer.
    pub fn opt_i32(&self, name: &str) -> Result<Option<i32>> {
        match self.opt(name) {
            None => Ok(None),
            Some(s) => s
                .trim()
                .parse::<i32>()
                .map(Some)
                .map_err(|_| self.invalid(format!("`{name}=\"{s}\"` is not an integer"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_numbers() {
        assert_eq!(
            esc("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;"
        );
        assert_eq!(num(450.0), "450");
        assert_eq!(num(0.1), "0.1");
        assert_eq!(num(-2.5), "-2.5");
    }

    #[test]
    fn element_lines_are_roxmltrees() {
        let text = "<?xml version=\"1.0\"?>\n<net>\n\n  <edge id=\"a\"/>\n  <edge id=\"b\"><lane/>\n  </edge>\r\n<x/></net>\n";
        let f = parse("x", text).unwrap();
        let mut n = 0;
        for node in f.doc.descendants().filter(|n| n.is_element()) {
            let want = f.doc.text_pos_at(node.range().start).row;
            assert_eq!(El::new(&f, node).line(), want, "{:?}", node.tag_name());
            n += 1;
        }
        assert_eq!(n, 5);
    }

    #[test]
    fn truncated_xml_is_an_error_with_a_line() {
        let e = parse("x.net.xml", "<net>\n  <edge id=\"a\">\n")
            .err()
            .unwrap();
        let s = e.to_string();
        assert!(s.starts_with("x.net.xml:"), "{s}");
        assert!(s.contains("not well-formed"), "{s}");
        assert!(parse("y", "not xml at all").is_err());
        assert!(parse("y", "").is_err());
    }
}
