//! The units of the keys and columns the tool writes, read off their names: every number
//! a report shows has its unit beside it.

/// Name endings and the unit they stand for, longest first where one ends another.
const SUFFIXES: [(&str, &str); 16] = [
    ("_mm_s", "mm/s"),
    ("_m_s", "m/s"),
    ("_rad_s", "rad/s"),
    ("_deg_s", "deg/s"),
    ("_mm_p95", "mm"),
    ("_deg_p95", "deg"),
    ("_mm", "mm"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_px", "px"),
    ("_hz", "Hz"),
    ("_kib", "KiB"),
    ("_m", "m"),
    ("_s", "s"),
    ("_fraction", "fraction"),
    ("_relative_error", "relative"),
];

/// The unit of a summary key, table column or scenario key, from its name's ending
/// (`time_to_1mm_s` → s, `camera.pixel_noise_px` → px, `final_translation_error_mm_median`
/// → mm); `None` for names without one (counts, flags, words).
pub fn unit_of_key(key: &str) -> Option<&'static str> {
    let key = key.rsplit('.').next().unwrap_or(key);
    let key = key
        .strip_suffix("_median")
        .or_else(|| key.strip_suffix("_p95"))
        .unwrap_or(key);
    if key == "depth_relative_error" || key == "realtime_factor" {
        return Some(if key == "realtime_factor" {
            "simulated s per wall s"
        } else {
            "relative"
        });
    }
    SUFFIXES
        .iter()
        .find(|(suffix, _)| key.ends_with(suffix))
        .map(|(_, unit)| *unit)
}

#[cfg(test)]
mod tests {
    use super::unit_of_key;

    #[test]
    fn units_come_from_the_name_endings() {
        for (key, unit) in [
            ("time_to_1mm_s", Some("s")),
            ("final_translation_error_mm", Some("mm")),
            ("steady_rotation_error_deg_p95", Some("deg")),
            ("final_translation_error_mm_median", Some("mm")),
            ("time_to_1mm_s_p95", Some("s")),
            ("max_speed_m_s", Some("m/s")),
            ("max_angular_speed_rad_s", Some("rad/s")),
            ("camera.pixel_noise_px", Some("px")),
            ("depth_true_m", Some("m")),
            ("position_limited_fraction", Some("fraction")),
            ("time_to_0_1deg_s", Some("s")),
            ("depth_relative_error", Some("relative")),
            ("max_joint_limit_violation_rad", Some("rad")),
            ("frames", None),
            ("converged", None),
            ("estimator.gamma2", None),
        ] {
            assert_eq!(unit_of_key(key), unit, "{key}");
        }
    }
}
