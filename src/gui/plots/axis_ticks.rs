//! Axis ticks at 1–2–5 steps, so that every plot's axes carry numbers a reader can use.
//!
//! egui_plot's default spacer divides the axes in decades and labels a decade only where its
//! marks are at least 60 px apart on x (20 px on y): a calibration over 7 iterations (57 px an
//! iteration) had the single label "0" on its x axis and its log residual from −14 to −2 only
//! "−10" on y. This spacer chooses the finest step of 1, 2 or 5 × 10ᵏ whose labels are far enough
//! apart to show at full strength, and divides it into minor steps for faint grid lines.

use egui_plot::{GridInput, GridMark};

/// The smallest of 1, 2, 5 × 10ᵏ that is at least `x` (> 0, finite); `None` otherwise.
pub fn nice_step_at_least(x: f64) -> Option<f64> {
    if !(x > 0.0 && x.is_finite()) {
        return None;
    }
    let decade = 10f64.powf(x.log10().floor());
    // The decade from `log10` may be one off where x is a power of ten: try the one below too.
    [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&s| s >= x * (1.0 - 1e-12))
}

/// How many minor steps one major step of `major` (from [`nice_step_at_least`]) is divided in:
/// 1 and 5 × 10ᵏ into fifths, 2 × 10ᵏ into quarters (so that minor steps are 1–2–5 values too).
fn minor_divisions(major: f64) -> u32 {
    let mantissa = major / 10f64.powf(major.log10().floor());
    if (mantissa - 2.0).abs() < 1e-6 { 4 } else { 5 }
}

/// The grid marks of one axis: majors (labelled) at the finest 1–2–5 step whose marks are at least
/// `label_px` apart, minors between them where they are at least `grid_min_px` apart.
/// `input.base_step_size` is egui_plot's: the data span of `grid_min_px` pixels (the plot's
/// `grid_spacing` lower end, which must be `grid_min_px`).
pub fn ticks(input: GridInput, label_px: f32, grid_min_px: f32) -> Vec<GridMark> {
    let per_px = input.base_step_size / f64::from(grid_min_px);
    let Some(major) = nice_step_at_least(per_px * f64::from(label_px)) else {
        return Vec::new();
    };
    let divisions = minor_divisions(major);
    let minor = major / f64::from(divisions);
    let (step, per_major) = if minor / per_px >= f64::from(grid_min_px) {
        (minor, divisions)
    } else {
        (major, 1)
    };
    let (lo, hi) = (
        input.bounds.0.min(input.bounds.1),
        input.bounds.0.max(input.bounds.1),
    );
    let (first, last) = ((lo / step).ceil(), (hi / step).floor());
    // A bound on the marks a plot can use (a few thousand pixels wide at the least spacing).
    if !(first.is_finite() && last.is_finite()) || last - first > 10_000.0 {
        return Vec::new();
    }
    let (first, last) = (first as i64, last as i64);
    (first..=last)
        .map(|i| {
            let is_major = i.rem_euclid(i64::from(per_major)) == 0;
            GridMark {
                value: i as f64 * step,
                step_size: if is_major { major } else { step },
            }
        })
        .collect()
}

/// The label of a mark from [`ticks`]: as many decimals as its step needs (0.5 → one, 0.05 →
/// two, 2 → none). egui_plot's default rounds −log10 of the step, which gives a step of 0.5 no
/// decimal and labelled 0.5 as "0".
pub fn label(mark: GridMark) -> String {
    let decimals = (-mark.step_size.log10() - 1e-9).ceil().max(0.0) as usize;
    // −0.0 (from −0.4 × 0, say) prints as "0".
    let value = if mark.value == 0.0 { 0.0 } else { mark.value };
    format!("{value:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_have_the_decimals_of_their_step() {
        let l = |value, step_size| label(GridMark { value, step_size });
        assert_eq!(l(0.5, 0.5), "0.5");
        assert_eq!(l(1.0, 0.5), "1.0");
        assert_eq!(l(0.15, 0.05), "0.15");
        assert_eq!(l(-10.0, 5.0), "-10");
        assert_eq!(l(0.3, 0.1), "0.3");
        assert_eq!(l(-0.0, 0.2), "0.0");
        assert_eq!(l(2000.0, 1000.0), "2000");
    }

    #[test]
    fn nice_steps_are_the_smallest_1_2_5_value_above() {
        for (x, want) in [
            (0.42, 0.5),
            (1.0, 1.0),
            (1.01, 2.0),
            (3.0, 5.0),
            (7.0, 10.0),
            (0.001, 0.001),
            (1234.0, 2000.0),
        ] {
            let got = nice_step_at_least(x).unwrap();
            assert!((got - want).abs() <= 1e-12 * want, "{x}: {got}");
        }
        assert_eq!(nice_step_at_least(0.0), None);
        assert_eq!(nice_step_at_least(f64::NAN), None);
    }

    #[test]
    fn seven_iterations_get_a_label_at_every_iteration() {
        // The calibration plot: x from 0 to 7 over 400 px, labels at least 80 px apart.
        let per_px = 7.0 / 400.0;
        let marks = ticks(
            GridInput {
                bounds: (0.0, 7.0),
                base_step_size: per_px * 24.0,
            },
            80.0,
            24.0,
        );
        let majors: Vec<f64> = marks
            .iter()
            .filter(|m| m.step_size == 2.0)
            .map(|m| m.value)
            .collect();
        assert_eq!(majors, [0.0, 2.0, 4.0, 6.0]);
        // Minor steps of 0.5 are 28.6 px apart (≥ 24): grid lines between the labels.
        assert!(marks.iter().any(|m| m.step_size == 0.5 && m.value == 0.5));
        // Every major is ≥ 80 px from the next one.
        assert!(2.0 / per_px >= 80.0);
    }

    #[test]
    fn minor_steps_too_close_are_left_out() {
        // y from −14 to −2 over 200 px, labels ≥ 30 px apart: majors every 2 (33 px), minors of
        // 0.5 would be 8 px apart, so none.
        let per_px = 12.0 / 200.0;
        let marks = ticks(
            GridInput {
                bounds: (-14.0, -2.0),
                base_step_size: per_px * 24.0,
            },
            30.0,
            24.0,
        );
        let values: Vec<f64> = marks.iter().map(|m| m.value).collect();
        assert_eq!(values, [-14.0, -12.0, -10.0, -8.0, -6.0, -4.0, -2.0]);
        assert!(marks.iter().all(|m| m.step_size == 2.0));
    }

    #[test]
    fn minors_too_close_leave_the_majors_alone() {
        // 1 px = 0.01; labels ≥ 10 px apart: majors of 0.1, whose fifths (2 px) are left out.
        let marks = ticks(
            GridInput {
                bounds: (0.0, 1.0),
                base_step_size: 0.01 * 24.0,
            },
            10.0,
            24.0,
        );
        assert_eq!(marks.len(), 11);
        assert!(marks.iter().all(|m| m.step_size == 0.1));
        assert!((marks[3].value - 0.3).abs() < 1e-15);
    }
}
