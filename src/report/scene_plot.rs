//! The error distribution of a picture run's reconstructed scene: a histogram (from the smallest
//! to the largest) of ‖m̄_i*(estimate) − m̄_i*‖ over every point reconstructed at the last frame, with its
//! median and RMS marked. The middle panel of `reconstruction.png` for pictures.

use super::chart::{framed_chart, Area, DrawError, Frame};
use plotters::prelude::*;

/// Bins of the histogram.
const BINS: usize = 24;

/// Counts of the finite `errors_mm` in [`BINS`] equal bins over [min, max]: (lowest
/// edge, bin width, counts).
pub(crate) fn histogram(errors_mm: &[f64]) -> (f64, f64, Vec<usize>) {
    let finite: Vec<f64> = errors_mm
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let low = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let high = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (low, width) = if high > low {
        (low, (high - low) / BINS as f64)
    } else if low.is_finite() {
        (low - 0.5, 1.0 / BINS as f64)
    } else {
        (0.0, 1.0 / BINS as f64)
    };
    let mut counts = vec![0usize; BINS];
    for e in finite {
        let bin = (((e - low) / width) as usize).min(BINS - 1);
        counts[bin] += 1;
    }
    (low, width, counts)
}

/// The histogram panel: one bar per bin, the median (dashed) and the RMS marked.
pub(crate) fn draw_scene_errors(
    area: &Area<'_>,
    errors_mm: &[f64],
    text: bool,
) -> Result<(), DrawError> {
    let caption = format!("error over all {} points [mm]", errors_mm.len());
    let frame = Frame {
        caption: (&caption, 18),
        desc: (Some("reconstruction error [mm]"), Some("points")),
        ..Frame::default()
    };
    let (low, width, counts) = histogram(errors_mm);
    let x_max = low + width * BINS as f64;
    // Head room above the tallest bar for the legend.
    let tallest = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let y_max = tallest * 1.35;
    let mut chart = framed_chart(area, &frame, text, low..x_max, 0.0..y_max)?;
    let fill = RGBColor(70, 110, 190);
    chart.draw_series(counts.iter().enumerate().map(|(i, &n)| {
        let x0 = low + i as f64 * width;
        Rectangle::new([(x0, 0.0), (x0 + 0.9 * width, n as f64)], fill.filled())
    }))?;
    let mut sorted: Vec<f64> = errors_mm
        .iter()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    sorted.sort_by(f64::total_cmp);
    if let Some(&median) = sorted.get(sorted.len() / 2) {
        let rms = (sorted.iter().map(|e| e * e).sum::<f64>() / sorted.len() as f64).sqrt();
        for (x, colour, label) in [(median, BLACK, "median"), (rms, RED, "RMS")] {
            let series = chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, 0.0), (x, tallest * 1.05)],
                colour.stroke_width(2),
            )))?;
            if text {
                series
                    .label(format!("{label} {x:.3} mm"))
                    .legend(move |(a, b)| PathElement::new(vec![(a, b), (a + 16, b)], colour));
            }
        }
        if text {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font((super::chart::FAMILY, 14))
                .draw()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_counts_every_finite_error_once() {
        let errors: Vec<f64> = (0..100)
            .map(|i| i as f64 * 0.01)
            .chain([f64::NAN])
            .collect();
        let (low, width, counts) = histogram(&errors);
        assert_eq!(low, 0.0);
        assert!((width - 0.99 / BINS as f64).abs() < 1e-12);
        assert_eq!(counts.iter().sum::<usize>(), 100);
        // The largest value falls in the last bin, not past it.
        assert!(counts[BINS - 1] >= 1);
        assert_eq!(histogram(&[]).2.iter().sum::<usize>(), 0);
        // One value: one bar, in a bin around it.
        let (low, width, counts) = histogram(&[0.2]);
        assert!(low < 0.2 && 0.2 < low + width * BINS as f64);
        assert_eq!(counts.iter().sum::<usize>(), 1);
    }
}
