//! The 3D view in an egui_kittest harness without a GPU renderer: it must say so instead of
//! crashing, and its mouse interaction (which does not depend on the renderer) must produce
//! the documented events.

#![cfg(feature = "gui")]

use egui::{Event, Modifiers, PointerButton, Pos2, pos2, vec2};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use emtsim::gui::view3d::{PresetView, Scene, View3d, ViewEvent, box_corners, demo::demo_scene};
use emtsim::sim::{TestVolume, presets};

struct State {
    view: View3d,
    scene: Scene,
    events: Vec<ViewEvent>,
}

fn harness(selected: Option<usize>) -> Harness<'static, State> {
    harness_sized(selected, vec2(900.0, 640.0))
}

/// [`harness`] in a window of `size` points.
fn harness_sized(selected: Option<usize>, size: egui::Vec2) -> Harness<'static, State> {
    let layout = presets::preset("b").unwrap();
    let volume = TestVolume::paper();
    let values: Vec<f64> = (0..volume.poses.len()).map(|j| j as f64 * 0.001).collect();
    let scene = demo_scene(&layout, &volume.poses, &values, "test value", selected);
    let state = State {
        view: View3d::new(None),
        scene,
        events: Vec::new(),
    };
    Harness::builder().with_size(size).build_ui_state(
        |ui, s: &mut State| {
            let ev = s.view.ui(ui, &s.scene);
            s.events.extend(ev);
        },
        state,
    )
}

fn press(h: &Harness<'_, State>, pos: Pos2, pressed: bool) {
    h.event(Event::PointerButton {
        pos,
        button: PointerButton::Primary,
        pressed,
        modifiers: Modifiers::NONE,
    });
}

/// Presses at `from`, moves in `steps` to `to` (one frame each), releases.
fn drag(h: &mut Harness<'_, State>, from: Pos2, to: Pos2, steps: usize) {
    h.hover_at(from);
    h.step();
    press(h, from, true);
    h.step();
    for k in 1..=steps {
        let p = from + (to - from) * (k as f32 / steps as f32);
        h.hover_at(p);
        h.step();
    }
    press(h, to, false);
    h.step();
}

fn coil_screen_centre(s: &State, i: usize) -> Pos2 {
    let p = s.view.camera.projector(s.view.last_rect().unwrap());
    let c = &s.scene.coils[i];
    p.project(c.centre_m + c.axis * 0.5 * c.height_m).unwrap().0
}

#[test]
fn without_gpu_the_view_says_so_and_does_not_panic() {
    let mut h = harness(Some(2));
    h.run();
    h.get_by_label_contains("No GPU renderer");
    assert!(!h.state().view.has_gpu());
    assert!(h.state().view.last_rect().unwrap().area() > 0.0);
    // Preset buttons exist and work without a GPU.
    h.get_by_label("Top").click();
    h.run();
    let cam = h.state().view.camera;
    assert!((cam.forward() - glam::Vec3::NEG_Z).length() < 1e-6);
}

#[test]
fn dragging_a_coil_selects_it_and_moves_it_under_the_pointer() {
    let mut h = harness(None);
    h.state_mut().view.set_view(PresetView::Top);
    h.run();
    let start = coil_screen_centre(h.state(), 0);
    let to = start + vec2(120.0, 0.0);
    drag(&mut h, start, to, 6);
    let s = h.state();
    assert_eq!(
        s.events.first(),
        Some(&ViewEvent::SelectCoil(Some(0))),
        "{:?}",
        s.events
    );
    assert_eq!(s.events.last(), Some(&ViewEvent::DragFinished { index: 0 }));
    let last_move = s
        .events
        .iter()
        .rev()
        .find_map(|e| match e {
            ViewEvent::MoveCoil { index: 0, centre_m } => Some(*centre_m),
            _ => None,
        })
        .expect("MoveCoil events");
    let c = &s.scene.coils[0];
    // From above, the grabbed point is on the top cap; it must end under the pointer.
    let projector = s.view.camera.projector(s.view.last_rect().unwrap());
    let grab_new = last_move.as_vec3() + c.axis * 0.5 * c.height_m;
    let (screen, _) = projector.project(grab_new).unwrap();
    assert!((screen - to).length() < 0.05, "{screen:?} vs {to:?}");
    // Top view: moving right on screen is +x; y and z keep their values (to the µm).
    let d = last_move - c.centre_m.as_dvec3();
    assert!(d.x > 0.01, "{d}");
    assert!(d.y.abs() < 1e-6 && d.z.abs() < 1e-6, "{d}");
}

#[test]
fn holding_z_moves_only_z() {
    let mut h = harness(None);
    h.state_mut().view.set_view(PresetView::Front);
    h.run();
    let start = coil_screen_centre(h.state(), 3);
    h.key_down(egui::Key::Z);
    drag(&mut h, start, start + vec2(70.0, -90.0), 5);
    h.key_up(egui::Key::Z);
    h.step();
    let s = h.state();
    let c = s.scene.coils[3].centre_m.as_dvec3();
    let moves: Vec<_> = s
        .events
        .iter()
        .filter_map(|e| match e {
            ViewEvent::MoveCoil { index: 3, centre_m } => Some(*centre_m),
            _ => None,
        })
        .collect();
    assert!(!moves.is_empty(), "{:?}", s.events);
    for m in &moves {
        assert!(
            (m.x - c.x).abs() < 1e-6 && (m.y - c.y).abs() < 1e-6,
            "{m} vs {c}"
        );
    }
    // Up on the screen in the front view is +z.
    assert!(moves.last().unwrap().z - c.z > 0.01);
}

#[test]
fn clicking_empty_space_deselects_and_clicking_a_coil_selects() {
    let mut h = harness(Some(1));
    h.state_mut().view.set_view(PresetView::Top);
    h.run();
    let rect = h.state().view.last_rect().unwrap();
    let empty = rect.left_bottom() + vec2(60.0, -60.0);
    h.hover_at(empty);
    h.step();
    press(&h, empty, true);
    h.step();
    press(&h, empty, false);
    h.step();
    assert_eq!(h.state().events, vec![ViewEvent::SelectCoil(None)]);
    let on_coil = coil_screen_centre(h.state(), 4);
    h.hover_at(on_coil);
    h.step();
    press(&h, on_coil, true);
    h.step();
    press(&h, on_coil, false);
    h.step();
    assert_eq!(
        h.state().events.last(),
        Some(&ViewEvent::SelectCoil(Some(4)))
    );
}

#[test]
fn hovering_a_coil_shows_its_text() {
    let mut h = harness(None);
    h.state_mut().view.set_view(PresetView::Top);
    h.run();
    let on_coil = coil_screen_centre(h.state(), 5);
    h.hover_at(on_coil);
    h.run();
    assert_eq!(
        h.state().view.hovered(),
        Some(emtsim::gui::view3d::PickTarget::Coil(5))
    );
    // The tooltip names the coil (egui may keep a second node for the tooltip's layer).
    assert!(h.query_all_by_label_contains("coil 6").count() >= 1);
    // Moving off the coil onto empty space clears it.
    let rect = h.state().view.last_rect().unwrap();
    h.hover_at(rect.left_bottom() + vec2(40.0, -40.0));
    h.run();
    assert_eq!(h.state().view.hovered(), None);
    assert_eq!(h.query_all_by_label_contains("coil 6").count(), 0);
}

#[test]
fn orbit_drag_on_empty_space_turns_the_camera() {
    let mut h = harness(None);
    h.run();
    let before = h.state().view.camera;
    let rect = h.state().view.last_rect().unwrap();
    let from = pos2(rect.left() + 40.0, rect.bottom() - 50.0);
    drag(&mut h, from, from + vec2(50.0, 0.0), 5);
    let after = h.state().view.camera;
    assert!(h.state().events.is_empty(), "{:?}", h.state().events);
    // Yaw turned by the horizontal motion (egui may swallow a few points as drag threshold).
    let dyaw = (before.yaw_rad - after.yaw_rad).rem_euclid(std::f32::consts::TAU);
    assert!(dyaw > 0.2 && dyaw <= 50.0 * 0.008 + 1e-4, "{dyaw}");
    assert_eq!(before.target_m, after.target_m);
}

/// The angles `(φ, θ)` of the last rotation of coil `index` among `events`.
fn last_rotation(events: &[ViewEvent], index: usize) -> Option<(f64, f64)> {
    events.iter().rev().find_map(|e| match e {
        ViewEvent::RotateCoil {
            index: i,
            phi_rad,
            theta_rad,
        } if *i == index => Some((*phi_rad, *theta_rad)),
        _ => None,
    })
}

#[test]
fn dragging_the_handle_tilts_the_selected_coil_towards_the_pointer() {
    use emtsim::sim::direction::axis_from_angles;
    let mut h = harness(Some(2));
    h.state_mut().view.set_view(PresetView::Iso);
    h.run();
    let s = h.state();
    let c = s.scene.coils[2].clone();
    // The knob sits on the axis at h/2 + max(2.5 r, 25 mm) from the centre.
    let dist = 0.5 * c.height_m + (2.5 * c.radius_m).max(0.025);
    let projector = s.view.camera.projector(s.view.last_rect().unwrap());
    // Seen from the side (not end-on) the handle is on the axis.
    let knob_m = s.view.handle_position_m(&s.scene).unwrap();
    assert!((knob_m - (c.centre_m + c.axis * dist)).length() < 1e-6);
    let knob = projector.project(knob_m).unwrap().0;
    let to = knob + vec2(-25.0, 10.0);
    drag(&mut h, knob, to, 5);
    let s = h.state();
    let (phi, theta) =
        last_rotation(&s.events, 2).unwrap_or_else(|| panic!("no RotateCoil in {:?}", s.events));
    assert_eq!(s.events.last(), Some(&ViewEvent::DragFinished { index: 2 }));
    assert!(
        !s.events
            .iter()
            .any(|e| matches!(e, ViewEvent::MoveCoil { .. }))
    );
    // The new axis puts the knob (on its sphere around the centre) under the pointer.
    let axis = axis_from_angles(phi, theta).as_vec3();
    let (screen, _) = projector.project(c.centre_m + axis * dist).unwrap();
    assert!((screen - to).length() < 0.5, "{screen:?} vs {to:?}");
    assert!(axis.dot(c.axis) < 0.999, "axis did not change");
}

#[test]
fn ctrl_wheel_turns_the_selected_coil_about_z() {
    use emtsim::gui::view3d::WHEEL_ROTATION_STEP_RAD;
    let mut h = harness(Some(1));
    h.run();
    let rect = h.state().view.last_rect().unwrap();
    h.hover_at(rect.center());
    h.step();
    let axis0 = h.state().scene.coils[1].axis;
    let d = h.state().view.camera.distance_m;
    h.event(Event::MouseWheel {
        unit: egui::MouseWheelUnit::Line,
        delta: vec2(0.0, 1.0),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Unknown,
        modifiers: Modifiers::CTRL,
    });
    h.step();
    let rotations = h
        .state()
        .events
        .iter()
        .filter(|e| matches!(e, ViewEvent::RotateCoil { .. }))
        .count();
    assert_eq!(rotations, 1);
    let (phi, theta) = last_rotation(&h.state().events, 1).expect("RotateCoil");
    // One notch (one line = 50 points) is +5° of φ at the same θ.
    let phi0 = (axis0.y as f64).atan2(axis0.x as f64);
    let theta0 = (axis0.z as f64).acos();
    assert!(
        (phi - phi0 - WHEEL_ROTATION_STEP_RAD).abs() < 1e-5,
        "{phi} {phi0}"
    );
    assert!((theta - theta0).abs() < 1e-5);
    // The gesture ends 0.4 s after the last notch with one DragFinished.
    for _ in 0..60 {
        h.step();
    }
    let finished = h
        .state()
        .events
        .iter()
        .filter(|e| matches!(e, ViewEvent::DragFinished { index: 1 }))
        .count();
    assert_eq!(finished, 1);
    // Ctrl+wheel rotated instead of zooming.
    assert_eq!(h.state().view.camera.distance_m, d);
}

#[test]
fn the_colour_legend_does_not_cover_the_volume_at_the_default_camera() {
    let mut h = harness(None);
    h.run();
    let s = h.state();
    let legend = s
        .view
        .last_legend_rect()
        .expect("the demo scene has a legend");
    let on_screen = box_on_screen(s);
    assert!(
        !on_screen.intersects(legend),
        "box {on_screen:?}, legend {legend:?}"
    );
    // And the box is still inside the view.
    assert!(s.view.last_rect().unwrap().contains_rect(on_screen));
}

/// The rectangle (points) that the volume's corners span on screen.
fn box_on_screen(s: &State) -> egui::Rect {
    let projector = s.view.camera.projector(s.view.last_rect().unwrap());
    let (lo, hi) = s.scene.volume_box_m.unwrap();
    let corners: Vec<Pos2> = box_corners(lo, hi)
        .into_iter()
        .map(|c| projector.project(c).unwrap().0)
        .collect();
    egui::Rect::from_points(&corners)
}

#[test]
fn a_legend_that_arrives_after_the_first_fit_moves_the_volume_beside_it() {
    // The workbench's first frames have no results and so no legend; the camera fitted then
    // must make room when the legend comes (the bug: the legend covered the box's corner). A
    // view narrower than tall, as in the workbench, where the box's width sets the fit.
    let mut h = harness_sized(None, vec2(500.0, 820.0));
    let legend = h.state_mut().scene.legend.take();
    h.run();
    // Fitted at the view's final size without a legend.
    let s = h.state_mut();
    s.view.reset_view(&s.scene);
    h.run();
    let before = box_on_screen(h.state());
    h.state_mut().scene.legend = legend;
    h.run();
    let s = h.state();
    let legend = s.view.last_legend_rect().unwrap();
    let after = box_on_screen(s);
    assert!(
        before.intersects(legend),
        "the test needs a fit that the legend covers"
    );
    assert!(
        !after.intersects(legend),
        "box {after:?}, legend {legend:?}"
    );
    assert!(
        s.view.last_rect().unwrap().contains_rect(after),
        "{after:?}"
    );
    // In a view this tall the box goes below the legend and keeps most of its size (79 %);
    // fitted into the width left of the legend's column instead, it kept 66 %.
    assert!(
        after.width() > 0.72 * before.width(),
        "{before:?} → {after:?}"
    );
}

#[test]
fn a_camera_the_user_has_moved_is_not_fitted_again_when_the_legend_arrives() {
    let mut h = harness_sized(None, vec2(500.0, 820.0));
    let legend = h.state_mut().scene.legend.take();
    h.run();
    let rect = h.state().view.last_rect().unwrap();
    let from = pos2(rect.left() + 40.0, rect.bottom() - 50.0);
    drag(&mut h, from, from + vec2(50.0, 0.0), 5);
    let orbited = h.state().view.camera;
    h.state_mut().scene.legend = legend;
    h.run();
    assert_eq!(h.state().view.camera, orbited);
}
