//! Error signals, controller, concurrent-learning depth estimator, reconstruction (issue 3).
