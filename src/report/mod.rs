//! Telemetry CSV, summary JSON, plots and frame dumps (issue 6).
