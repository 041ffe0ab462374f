//! Errors of scenario loading, overriding and validation.
//!
//! Every error names where the scenario came from (its file, or the name given to
//! [`Scenario::from_str`](super::Scenario::from_str)); parse errors also carry the line and
//! column and the dotted key path; validation errors name the key and its value.

use std::fmt;
use std::path::PathBuf;

/// One thing wrong with a scenario that parsed: the key, its value and why it is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted key path, e.g. `camera.rate_hz`.
    pub key: String,
    /// The offending value as written (or as understood, for derived values).
    pub value: String,
    /// Why the value is refused.
    pub reason: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {}: {}", self.key, self.value, self.reason)
    }
}

/// Errors from [`Scenario`](super::Scenario) loading, overriding and validation.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The scenario file could not be read.
    #[error("cannot read scenario file {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid TOML, or does not fit the scenario schema (unknown key, wrong
    /// type, missing field).
    #[error("{origin}{}: {}{message}", location(*line, *column), key_prefix(key))]
    Parse {
        /// Where the text came from (file path or a given name).
        origin: String,
        /// 1-based line of the offending text, when known.
        line: Option<usize>,
        /// 1-based column of the offending text, when known.
        column: Option<usize>,
        /// Dotted key path of the offending entry, when it could be determined.
        key: Option<String>,
        /// The TOML/serde message (names the unknown field, the expected type, ...).
        message: String,
    },
    /// A `--set key=value` override could not be applied.
    #[error("{origin}: --set {assignment}: {reason}")]
    Override {
        /// Where the scenario came from.
        origin: String,
        /// The assignment as given on the command line.
        assignment: String,
        /// What is wrong (unknown key, bad value, ...).
        reason: String,
    },
    /// The scenario parsed but some values are not usable; all problems found are listed.
    #[error("{origin}: invalid scenario:{}", list(problems))]
    Invalid {
        /// Where the scenario came from.
        origin: String,
        /// Every problem found (never empty).
        problems: Vec<Problem>,
    },
}

impl ScenarioError {
    /// The problems of an [`ScenarioError::Invalid`] error (empty for other variants).
    pub fn problems(&self) -> &[Problem] {
        match self {
            ScenarioError::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }
}

fn location(line: Option<usize>, column: Option<usize>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!(":{l}:{c}"),
        (Some(l), None) => format!(":{l}"),
        _ => String::new(),
    }
}

fn key_prefix(key: &Option<String>) -> String {
    match key {
        Some(k) if !k.is_empty() => format!("in `{k}`: "),
        _ => String::new(),
    }
}

fn list(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("\n  - {p}")).collect()
}

/// Turn a toml deserialisation error on `text` into a [`ScenarioError::Parse`].
pub(crate) fn parse_error(origin: &str, text: &str, err: &toml::de::Error) -> ScenarioError {
    let (line, column, key) = match err.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let (l, c) = line_column(text, start);
            (Some(l), Some(c), key_path_at(text, start))
        }
        None => (None, None, None),
    };
    ScenarioError::Parse {
        origin: origin.to_string(),
        line,
        column,
        key,
        message: err.message().trim().to_string(),
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..offset].chars().count() + 1;
    (line, column)
}

/// Best-effort dotted key path of the entry at byte `offset`: the enclosing `[table]` header
/// plus the key written on the offending line (or the key under the offset, for an unknown
/// key). Handles the layout scenario files use (tables, `key = value`, inline tables on one
/// line); returns `None` when nothing sensible is found.
pub(crate) fn key_path_at(text: &str, offset: usize) -> Option<String> {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = &text[line_start..line_end];
    let col = offset - line_start;

    // Enclosing table: the header on this line, or the nearest header above.
    let mut section: Option<String> = None;
    if let Some(h) = header_of(line) {
        return Some(h);
    }
    for l in text[..line_start].lines().rev() {
        if let Some(h) = header_of(l) {
            section = Some(h);
            break;
        }
    }

    // Keys on this line up to the offset: `a = { b = 1, c = ...`. Collect the chain of keys
    // whose inline table (or value) encloses the offset.
    let mut chain: Vec<String> = Vec::new();
    let prefix = &line[..col];
    // The key under the offset (unknown field errors point at the key itself).
    let rest = &line[col..];
    let under: String = rest
        .chars()
        .take_while(|c| is_key_char(*c) || *c == '.')
        .collect();
    let mut depth_keys: Vec<(usize, String)> = Vec::new(); // (brace depth, key)
    let mut depth = 0usize;
    let mut in_str: Option<char> = None;
    let mut token = String::new();
    let mut last_token = String::new();
    for c in prefix.chars() {
        if let Some(q) = in_str {
            if c == q {
                in_str = None;
            }
            continue;
        }
        match c {
            '"' | '\'' => in_str = Some(c),
            '#' => break,
            '{' => {
                depth += 1;
                token.clear();
            }
            '}' => {
                depth = depth.saturating_sub(1);
                depth_keys.retain(|(d, _)| *d <= depth);
                token.clear();
            }
            '=' => {
                let k = if token.trim().is_empty() {
                    last_token.clone()
                } else {
                    token.trim().to_string()
                };
                depth_keys.retain(|(d, _)| *d < depth);
                depth_keys.push((depth, k));
                token.clear();
            }
            ',' | '[' | ']' => {
                // Inside an inline table a comma ends a key = value pair.
                depth_keys.retain(|(d, _)| *d < depth || c != ',');
                token.clear();
            }
            c if is_key_char(c) || c == '.' => token.push(c),
            _ => {
                if !token.is_empty() {
                    last_token = std::mem::take(&mut token);
                }
            }
        }
    }
    chain.extend(depth_keys.into_iter().map(|(_, k)| k));
    let at_key_start = prefix
        .chars()
        .last()
        .is_none_or(|c| !is_key_char(c) && c != '.');
    if !under.is_empty() && at_key_start {
        // Only a key when followed by `=` (otherwise it is a bare value such as `true`).
        let after = rest[under.len()..].trim_start();
        if after.starts_with('=') {
            chain.push(under);
        }
    }
    let mut parts: Vec<String> = Vec::new();
    if let Some(s) = section {
        parts.push(s);
    }
    parts.extend(chain.into_iter().filter(|k| !k.is_empty()));
    if parts.is_empty() {
        None
    } else {
        Some(parts.join("."))
    }
}

fn is_key_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// The dotted name of a `[table]` or `[[array.of.tables]]` header line.
fn header_of(line: &str) -> Option<String> {
    let t = line.trim();
    if !t.starts_with('[') {
        return None;
    }
    let inner = t.trim_start_matches('[');
    let end = inner.find(']')?;
    let name: String = inner[..end]
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    if name.is_empty() {
        None
    } else {
        Some(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_path_from_offsets() {
        let text = "a = 1\n[camera]\nrate_hz = \"fast\"\n[initial]\ncamera_pose = { xyz = [1, 2], rpy = \"x\" }\n";
        let off = text.find("\"fast\"").unwrap();
        assert_eq!(key_path_at(text, off).as_deref(), Some("camera.rate_hz"));
        let off = text.find("rate_hz").unwrap();
        assert_eq!(key_path_at(text, off).as_deref(), Some("camera.rate_hz"));
        let off = text.find("\"x\"").unwrap();
        assert_eq!(
            key_path_at(text, off).as_deref(),
            Some("initial.camera_pose.rpy")
        );
        let off = text.find("[1, 2]").unwrap();
        assert_eq!(
            key_path_at(text, off).as_deref(),
            Some("initial.camera_pose.xyz")
        );
        let off = text.find("[initial]").unwrap();
        assert_eq!(key_path_at(text, off).as_deref(), Some("initial"));
        assert_eq!(key_path_at(text, 4).as_deref(), Some("a"));
        assert_eq!(line_column(text, text.find("rate_hz").unwrap()), (3, 1));
    }

    #[test]
    fn array_of_tables_header() {
        let text = "[[desired.waypoints]]\nt = \"soon\"\n";
        let off = text.find("\"soon\"").unwrap();
        assert_eq!(
            key_path_at(text, off).as_deref(),
            Some("desired.waypoints.t")
        );
    }
}
