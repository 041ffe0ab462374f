//! An error and its causes as text, one rule for every front end (the CLI, the Python
//! package, the sweep and comparison tables, the validation's problems): outermost first,
//! each trimmed, and a cause whose text the last one shown already holds left out (an
//! error that prints its source inline is not followed by it again).

/// The messages of `e` and its sources, outermost first, by the rule above.
pub fn causes(e: &dyn std::error::Error) -> Vec<String> {
    let mut out = vec![e.to_string().trim_end().to_string()];
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string().trim_end().to_string();
        if !out.last().is_some_and(|last| last.contains(&text)) {
            out.push(text);
        }
        cause = c.source();
    }
    out
}

/// [`causes`] joined by ": ", on one line.
pub fn one_line(e: &dyn std::error::Error) -> String {
    causes(e).join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("outer: {0}")]
    struct Inline(#[source] Inner);

    #[derive(Debug, thiserror::Error)]
    #[error("outer")]
    struct Wrapped(#[source] Inner);

    #[derive(Debug, thiserror::Error)]
    #[error("inner")]
    struct Inner;

    /// A cause its parent prints inline is not repeated; one it does not is added.
    #[test]
    fn a_cause_shown_inline_is_not_repeated() {
        assert_eq!(one_line(&Inline(Inner)), "outer: inner");
        assert_eq!(causes(&Wrapped(Inner)), vec!["outer", "inner"]);
        assert_eq!(one_line(&Wrapped(Inner)), "outer: inner");
    }
}
