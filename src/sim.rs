//! The ideal free-flying camera bed and the arm loop (issues 3 and 6).
