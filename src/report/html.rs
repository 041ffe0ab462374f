//! Self-contained HTML pages: headings, tables and images inlined as base64 `data:` URIs,
//! one file with its styles and nothing to fetch, so it opens in any browser as it is and
//! can be mailed or archived alone.
//!
//! A page's small inline script counts the images that decoded once the page has loaded
//! and says so at its foot (`<p id="image-check">`): a reader sees at once if one is
//! broken, and a test can read the count from the rendered page.

use super::{write_atomic, ReportError};
use std::fmt::Write as _;
use std::path::Path;

/// A page being built: sections of HTML in order.
#[derive(Debug, Clone, Default)]
pub struct Page {
    title: String,
    body: String,
}

/// The page's styles: readable tables, images no wider than the window.
const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1100px;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #bbb;padding:3px 8px;text-align:left;vertical-align:top}\
th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1.5em 0}figcaption{font-weight:bold;margin-bottom:.3em}img{max-width:100%;height:auto;border:1px solid #ddd}\
.side{display:flex;flex-wrap:wrap;gap:1em}.side figure{flex:1 1 300px;margin:0}\
.bad{color:#b00}.good{color:#070}pre{background:#f6f6f6;padding:.5em;overflow:auto}";

/// Counts the images that decoded and writes the count into `#image-check`.
const CHECK_SCRIPT: &str = "window.addEventListener('load',function(){\
var imgs=document.images,ok=0;for(var i=0;i<imgs.length;i++){if(imgs[i].complete&&imgs[i].naturalWidth>0){ok++;}}\
var p=document.getElementById('image-check');p.textContent='images decoded: '+ok+' of '+imgs.length;\
p.className=ok===imgs.length?'good':'bad';});";

impl Page {
    /// A page titled `title` (also its first heading).
    pub fn new(title: &str) -> Self {
        let mut p = Page {
            title: title.to_string(),
            body: String::new(),
        };
        let _ = writeln!(p.body, "<h1>{}</h1>", escape(title));
        p
    }

    /// A section heading.
    pub fn heading(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<h2>{}</h2>", escape(text));
        self
    }

    /// A paragraph of text, with an optional class (`good`, `bad`).
    pub fn paragraph(&mut self, text: &str, class: Option<&str>) -> &mut Self {
        match class {
            Some(c) => writeln!(self.body, "<p class=\"{}\">{}</p>", escape(c), escape(text)),
            None => writeln!(self.body, "<p>{}</p>", escape(text)),
        }
        .ok();
        self
    }

    /// A table: `header` cells, then each row's cells. Cells that read as numbers are
    /// right-aligned.
    pub fn table(&mut self, header: &[String], rows: &[Vec<String>]) -> &mut Self {
        self.body.push_str("<table>\n<tr>");
        for h in header {
            let _ = write!(self.body, "<th>{}</th>", escape(h));
        }
        self.body.push_str("</tr>\n");
        for row in rows {
            self.body.push_str("<tr>");
            for c in row {
                let class = if is_number(c) { " class=\"num\"" } else { "" };
                let _ = write!(self.body, "<td{class}>{}</td>", escape(c));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</table>\n");
        self
    }

    /// The image file at `path` (PNG or GIF) inlined, under `caption`.
    pub fn image(&mut self, caption: &str, path: &Path) -> Result<&mut Self, ReportError> {
        let figure = figure_html(caption, path)?;
        self.body.push_str(&figure);
        Ok(self)
    }

    /// Images side by side (each `(caption, file)`), wrapping on narrow windows.
    pub fn images_side_by_side(
        &mut self,
        images: &[(String, &Path)],
    ) -> Result<&mut Self, ReportError> {
        self.body.push_str("<div class=\"side\">\n");
        for (caption, path) in images {
            let figure = figure_html(caption, path)?;
            self.body.push_str(&figure);
        }
        self.body.push_str("</div>\n");
        Ok(self)
    }

    /// Relative links to other files, each `(text, href)`.
    pub fn links(&mut self, links: &[(String, String)]) -> &mut Self {
        self.body.push_str("<ul>\n");
        for (text, href) in links {
            let _ = writeln!(
                self.body,
                "<li><a href=\"{}\">{}</a></li>",
                escape(href),
                escape(text)
            );
        }
        self.body.push_str("</ul>\n");
        self
    }

    /// Preformatted text (a scenario file), folded away under `summary`.
    pub fn folded_text(&mut self, summary: &str, text: &str) -> &mut Self {
        let _ = writeln!(
            self.body,
            "<details><summary>{}</summary><pre>{}</pre></details>",
            escape(summary),
            escape(text)
        );
        self
    }

    /// The whole document.
    pub fn html(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{}\
             <p id=\"image-check\">images not checked (scripts off)</p>\n\
             <script>{CHECK_SCRIPT}</script>\n</body>\n</html>\n",
            escape(&self.title),
            self.body
        )
    }

    /// Write the document to `path` (atomically).
    pub fn write(&self, path: &Path) -> Result<(), ReportError> {
        write_atomic(path, self.html().as_bytes())
    }
}

/// A `<figure>` with the image at `path` inlined.
fn figure_html(caption: &str, path: &Path) -> Result<String, ReportError> {
    let bytes = std::fs::read(path).map_err(|e| ReportError::read(path, e))?;
    let mime = match path.extension().and_then(|e| e.to_str()) {
        Some("gif") => "image/gif",
        Some("jpg" | "jpeg") => "image/jpeg",
        _ => "image/png",
    };
    Ok(format!(
        "<figure><figcaption>{}</figcaption><img alt=\"{}\" src=\"data:{mime};base64,{}\"></figure>\n",
        escape(caption),
        escape(caption),
        base64(&bytes)
    ))
}

/// True for a cell that reads as a number (`-1.5e-3`, `42`).
fn is_number(s: &str) -> bool {
    !s.is_empty() && s.parse::<f64>().is_ok()
}

/// `text` with the characters HTML gives meaning to escaped.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A number as a table shows it: up to four significant digits, integers whole, `-` for
/// none.
pub fn number_cell(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(v) if !v.is_finite() => format!("{v}"),
        Some(v) if v == v.trunc() && v.abs() < 1e9 => format!("{v:.0}"),
        Some(v) if v.abs() >= 1e-3 && v.abs() < 1e5 => {
            let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
            format!("{v:.digits$}")
        }
        Some(v) => format!("{v:.3e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::temp_dir;

    #[test]
    fn base64_matches_the_rfc_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain}");
        }
    }

    #[test]
    fn a_page_has_its_tables_and_images_inline_and_escapes_text() {
        let dir = temp_dir("html");
        let png = dir.join("a.png");
        image::RgbImage::from_pixel(3, 2, image::Rgb([10, 20, 30]))
            .save(&png)
            .unwrap();
        let mut page = Page::new("run <1> & more");
        page.heading("summary")
            .table(
                &["quantity".into(), "value".into()],
                &[
                    vec!["error".into(), "1.5".into()],
                    vec!["why".into(), "a<b".into()],
                ],
            )
            .paragraph("done", Some("good"));
        page.image("a plot", &png).unwrap();
        let html = page.html();
        assert!(html.starts_with("<!DOCTYPE html>"));
        assert!(html.contains("<title>run &lt;1&gt; &amp; more</title>"));
        assert!(html.contains("<td class=\"num\">1.5</td>") && html.contains("<td>a&lt;b</td>"));
        // The image is the file, byte for byte, as a data URI: nothing to fetch.
        let b64 = base64(&std::fs::read(&png).unwrap());
        assert!(html.contains(&format!("src=\"data:image/png;base64,{b64}\"")));
        assert!(!html.contains("src=\"a.png\"") && !html.contains("http"));
        let err = page.image("gone", &dir.join("missing.png")).unwrap_err();
        assert!(err.to_string().contains("missing.png"), "{err}");
    }

    #[test]
    fn numbers_are_shown_to_four_digits() {
        assert_eq!(number_cell(None), "-");
        assert_eq!(number_cell(Some(300.0)), "300");
        assert_eq!(number_cell(Some(0.151234)), "0.1512");
        assert_eq!(number_cell(Some(12.3456)), "12.35");
        assert_eq!(number_cell(Some(2.5e-7)), "2.500e-7");
        assert!(is_number("-1.5e-3") && !is_number("paper") && !is_number(""));
    }
}
