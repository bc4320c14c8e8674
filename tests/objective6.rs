//! Issue 14 item 3: the orientation objectives of a 6-DOF sensor add the roll.

use emtsim::experiments::layout_objective::{Objective, evaluate_objective};
use emtsim::experiments::sixdof_accuracy::{Accuracy6Summary, accuracy6, poses6_of};
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::{NoiseModel, TestVolume};
use std::path::Path;

fn layout() -> emtsim::sim::Layout {
    load_layout(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap()
}

/// The Monte-Carlo forms of a 6-DOF layout are the 6-DOF accuracy sweep's RMS figures (the
/// other code path, `emtsim accuracy` with the same seed): min-rmse its RMS position error and
/// min-axis-rmse its RMS rotation angle (axis and roll error together), to 1e-12 relative; the
/// rotation RMS is larger than the roll RMS alone and than the axis part alone (both terms count).
#[test]
fn monte_carlo_objectives_of_a_6dof_layout_are_its_accuracy_sweep() {
    let layout = layout();
    let seed = 3;
    let results = accuracy6(
        &layout,
        &poses6_of(&TestVolume::paper()),
        NoiseModel::Dbw(-100.0),
        seed,
    )
    .unwrap();
    let s = Accuracy6Summary::of(&results);
    let f2 = evaluate_objective(&layout, Objective::MinRmse, seed).unwrap() * 1e3;
    let axis = evaluate_objective(&layout, Objective::MinAxisRmse, seed)
        .unwrap()
        .to_degrees();
    assert!(
        (f2 - s.position_mm.rms).abs() <= 1e-12 * f2,
        "{f2} vs {}",
        s.position_mm.rms
    );
    assert!(
        (axis - s.rotation_deg.rms).abs() <= 1e-12 * axis,
        "{axis} vs {}",
        s.rotation_deg.rms
    );
    assert!(axis > s.roll_deg.rms);
    assert!(axis.powi(2) - s.roll_deg.rms.powi(2) > 0.1 * axis.powi(2));
    let w = emtsim::experiments::layout_objective::DEFAULT_WEIGHTS;
    let c = evaluate_objective(&layout, Objective::MinCombined(w), seed).unwrap();
    assert!((c - (w.position * f2 + w.axis * axis)).abs() <= 1e-12 * c);
}

/// expected-axis of a 6-DOF layout (√ of the mean trace of the CRLB rotation covariance) is what
/// min-axis-rmse estimates: its square within 10 % of the mean over 5 seeds of min-axis-rmse²
/// (the 6-DOF solver is efficient on layout b: errors small against the distances).
#[test]
fn expected_axis_of_a_6dof_layout_predicts_the_monte_carlo_rotation_rmse() {
    let layout = layout();
    let expected = evaluate_objective(&layout, Objective::ExpectedAxis, 0).unwrap();
    let mc2: f64 = (1..=5)
        .map(|s| {
            evaluate_objective(&layout, Objective::MinAxisRmse, s)
                .unwrap()
                .powi(2)
        })
        .sum::<f64>()
        / 5.0;
    let ratio = expected.powi(2) / mc2;
    assert!((ratio - 1.0).abs() < 0.1, "CRLB² / MC² = {ratio}");
}
