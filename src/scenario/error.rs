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

/// Deserialise `text` as a `T`, tracking the key path of the entry that fails.
///
/// On error: the dotted path (`camera.rate_hz`, `desired.waypoints[1].t`; `None` at the
/// top level) and the TOML/serde error, which carries the byte span of the offending text.
pub(crate) fn from_toml<T: serde::de::DeserializeOwned>(
    text: &str,
) -> Result<T, (Option<String>, toml::de::Error)> {
    let de = toml::Deserializer::new(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let key = (!key.is_empty() && key != ".").then_some(key);
        (key, e.into_inner())
    })
}

/// Parse `text` as a `T`; failures become a [`ScenarioError::Parse`] naming `origin`, the
/// line and column of the offending text and its key path.
pub(crate) fn parse<T: serde::de::DeserializeOwned>(
    origin: &str,
    text: &str,
) -> Result<T, ScenarioError> {
    from_toml(text).map_err(|(key, err)| {
        let (line, column) = match err.span() {
            Some(span) => {
                let (l, c) = line_column(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        ScenarioError::Parse {
            origin: origin.to_string(),
            line,
            column,
            key,
            message: err.message().trim().to_string(),
        }
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Pose {
        #[allow(dead_code)]
        xyz: Vec<f64>,
        #[allow(dead_code)]
        rpy: Vec<f64>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Camera {
        #[allow(dead_code)]
        rate_hz: Option<f64>,
        #[allow(dead_code)]
        pose: Option<Pose>,
        #[allow(dead_code)]
        waypoints: Option<Vec<BTreeMap<String, f64>>>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        #[allow(dead_code)]
        camera: Camera,
    }

    fn key_and_place(text: &str) -> (Option<String>, Option<usize>, Option<usize>) {
        match parse::<Doc>("t.toml", text) {
            Err(ScenarioError::Parse {
                key, line, column, ..
            }) => (key, line, column),
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn parse_errors_name_the_key_line_and_column() {
        let (key, line, column) = key_and_place("[camera]\nrate_hz = \"fast\"\n");
        assert_eq!(key.as_deref(), Some("camera.rate_hz"));
        assert_eq!((line, column), (Some(2), Some(11)));
        let (key, line, _) = key_and_place("[camera]\nrate_hx = 1.0\n");
        assert_eq!(key.as_deref(), Some("camera.rate_hx"));
        assert_eq!(line, Some(2));
        let (key, _, _) = key_and_place("[camera]\npose = { xyz = [1.0], rpy = \"x\" }\n");
        assert_eq!(key.as_deref(), Some("camera.pose.rpy"));
        let (key, _, _) =
            key_and_place("[[camera.waypoints]]\nt = 1.0\n[[camera.waypoints]]\nt = \"soon\"\n");
        assert_eq!(key.as_deref(), Some("camera.waypoints[1].t"));
        let (key, line, _) = key_and_place("[camra]\n");
        assert_eq!(key.as_deref(), Some("camra"));
        assert_eq!(line, Some(1));
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        let text = "a = \"é\"\nb = 1\n";
        assert_eq!(line_column(text, text.find('b').unwrap()), (2, 1));
        assert_eq!(line_column(text, text.rfind('"').unwrap()), (1, 7));
    }
}
