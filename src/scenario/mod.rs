//! Scenario files: serde configuration and validation (issue 6).
