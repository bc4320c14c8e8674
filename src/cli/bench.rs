//! `emtsim bench`: the speed figures of the core, measured in-process.

use super::table3::table3;
use crate::sim::global_search::GlobalSearch;
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::presets::preset;
use crate::sim::{AccuracySweep, ForwardModel, NoiseModel, TestVolume};
use anyhow::Result;
use std::hint::black_box;
use std::time::Instant;

/// Options of `emtsim bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also measure each fast path beside the code it replaced, in this process (CSV writing and
    /// reading, the search's lattice scan, the sweep's loop).
    #[arg(long, conflicts_with = "gui")]
    pub compare: bool,
    /// Benchmark the workbench instead: open its window under the current display, drag a coil
    /// for `--frames` frames and report the frame times and the latency from an edit to its map.
    #[arg(long)]
    pub gui: bool,
    /// Frames of dragging for `--gui`.
    #[arg(long, default_value_t = 600, requires = "gui")]
    pub frames: usize,
    /// The plots tab shown while dragging for `--gui` (summary, histograms, layers, slice,
    /// calibration, kalman, optimise, protocol).
    #[arg(long, default_value = "summary", requires = "gui")]
    pub tab: String,
    /// For `--gui`: measure one drawing setting side by side in the same run, the frames
    /// alternating in blocks of 20 between the workbench as it is (A) and with the setting
    /// switched (B): no-feathering, no-ground-grid, no-map, no-view-text, opaque-view,
    /// no-text, no-widget-fill, no-layout-panel, no-plots-panel, no-view, no-images, fine-plot-grid,
    /// no-plot-grid or blank (an empty window).
    #[arg(long, value_name = "VARIANT", requires = "gui")]
    pub gui_compare: Option<String>,
    /// For `--gui`: print, for one frame, what egui hands the rasteriser per panel (shapes,
    /// triangles, draw calls, pixels of triangles) and the layout panel's shapes by kind.
    #[arg(long, requires = "gui")]
    pub census: bool,
    /// Also run the default F2 search from preset b in the box (`emtsim optimize --preset b
    /// --objective min-rmse --region box`: about 10^4 evaluations, tens of seconds) and report
    /// its time, evaluations and result.
    #[arg(long, conflicts_with = "gui")]
    pub optimize: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Seconds of the fastest of `reps` runs of `f`.
fn best_of(reps: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Runs `f` on a pool of one thread (the per-core figures).
fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> Result<T> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()?
        .install(f))
}

/// Runs `emtsim bench`.
pub fn run(args: &Args) -> Result<()> {
    if args.gui {
        return gui_bench(args);
    }
    let layout = preset("b")?;
    let sweep = AccuracySweep::new(&layout, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1)?;
    let model = ForwardModel::new(&layout)?;
    let measured: Vec<Vec<f64>> = (0..sweep.len())
        .map(|j| sweep.measured(j))
        .collect::<Result<_, _>>()?;

    // One solve from the true pose (a near start): the median over 5 passes of the 726 test
    // poses, each timed per pose, and the mean of the whole passes.
    let mut per_solve = Vec::new();
    let t_all = Instant::now();
    for _ in 0..5 {
        for (j, u) in measured.iter().enumerate() {
            let t = Instant::now();
            black_box(solve_with_retries(
                &model,
                u,
                &sweep.pose(j),
                sweep.options,
            )?);
            per_solve.push(t.elapsed().as_secs_f64());
        }
    }
    let solve_mean_us = t_all.elapsed().as_secs_f64() / per_solve.len() as f64 * 1e6;
    let solve_us = median(per_solve) * 1e6;

    // Field evaluations: one channel's voltage at one pose.
    let mut out = vec![0.0; model.n_coils()];
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        for j in 0..sweep.len() {
            model.voltages(&sweep.pose(j), &mut out)?;
            black_box(&out);
        }
    }
    let evals = (reps * sweep.len() * model.n_coils()) as f64;
    let evals_per_s = evals / t.elapsed().as_secs_f64();

    // The 726-pose sweep on one thread, per pose (best of 5), against the mean solve.
    let sweep_s = one_thread(|| {
        best_of(5, || {
            black_box(sweep.run()?);
            Ok(())
        })
    })??;
    let sweep_us = sweep_s / sweep.len() as f64 * 1e6;

    // `solve` without --init at -100 dBW, one thread, the first 100 paper poses.
    let search = GlobalSearch::default();
    let search_ms = one_thread(|| -> Result<f64> {
        let prepared = search.prepare(&model);
        let t = Instant::now();
        for u in measured.iter().take(100) {
            black_box(prepared.solve(u, SolverOptions::default())?);
        }
        Ok(t.elapsed().as_secs_f64() / 100.0 * 1e3)
    })??;

    // `emtsim forward` on 10^6 poses, in-process: read, compute, write (all threads).
    let csv = csv_figures(&layout)?;

    let t = Instant::now();
    black_box(table3(1)?);
    let table3_s = t.elapsed().as_secs_f64();

    // `emtsim table3` as a user runs it: a new process, start-up included (median of 5).
    let exe = std::env::current_exe()?;
    let mut runs = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let status = std::process::Command::new(&exe)
            .args(["table3", "--json"])
            .stdout(std::process::Stdio::null())
            .status()?;
        anyhow::ensure!(status.success(), "emtsim table3 failed: {status}");
        runs.push(t.elapsed().as_secs_f64());
    }
    let table3_process_s = median(runs);
    let f2 = super::bench_f2::F2Figures::measure(&layout, args.optimize)?;
    let compare = if args.compare {
        Some(super::bench_compare::compare(&layout, &sweep, &measured)?)
    } else {
        None
    };

    if args.json {
        let mut v = serde_json::json!({
            "solve_median_us": solve_us,
            "solve_mean_us": solve_mean_us,
            "field_evaluations_per_s": evals_per_s,
            "sweep_us_per_pose_one_thread": sweep_us,
            "sweep_to_solve_ratio": sweep_us / solve_mean_us,
            "solve_search_ms_per_pose": search_ms,
            "forward_1e6_poses_s": csv.forward_s,
            "csv_write_1e6x8_s": csv.write_s,
            "csv_read_1e6x5_s": csv.read_s,
            "table3_wall_s": table3_s,
            "table3_process_wall_s": table3_process_s,
            "threads": rayon::current_num_threads(),
            "avx2": cfg!(target_arch = "x86_64") && avx2(),
        });
        f2.add_json(&mut v);
        if let Some(c) = compare {
            v["compare"] = c.json();
        }
        super::common::print_json(&v)?;
    } else {
        println!(
            "one solve (layout b, -100 dBW, median of 3630): {solve_us:.2} us (mean {solve_mean_us:.2} us)"
        );
        println!(
            "field evaluations (one channel at one pose):    {:.1} million/s",
            evals_per_s / 1e6
        );
        println!(
            "726-pose sweep on one thread:                   {sweep_us:.2} us a pose ({:.2}x the mean solve)",
            sweep_us / solve_mean_us
        );
        println!("solve without --init (b, -100 dBW, 1 thread):   {search_ms:.3} ms a pose");
        println!(
            "emtsim forward, 10^6 poses, in-process:         {:.3} s (write 8e6 numbers {:.3} s, read 5e6 {:.3} s)",
            csv.forward_s, csv.write_s, csv.read_s
        );
        println!(
            "table3 (5808 solves, {} threads), in-process:   {:.1} ms",
            rayon::current_num_threads(),
            table3_s * 1e3
        );
        println!(
            "emtsim table3 as a new process (median of 5):  {:.1} ms",
            table3_process_s * 1e3
        );
        print!("{}", f2.lines());
        if let Some(c) = compare {
            print!("{}", c.table());
        }
    }
    Ok(())
}

fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The CSV figures: `emtsim forward` on 10^6 poses in-process, and the writer and reader alone.
struct CsvFigures {
    forward_s: f64,
    write_s: f64,
    read_s: f64,
}

/// 10^6 poses over the paper's volume (a 100×100×100 grid with the paper's orientation sweep).
pub(super) fn million_poses() -> Vec<crate::sim::Pose> {
    let grid = crate::sim::test_volume::GridSpec::from_ranges(
        [-250.0, -250.0, 50.0],
        [245.0, 245.0, 545.0],
        [5.0, 5.0, 5.0],
    )
    .expect("a valid grid");
    TestVolume::grid_with_sweep("bench", grid).poses
}

fn csv_figures(layout: &crate::sim::Layout) -> Result<CsvFigures> {
    let dir = tempfile::tempdir()?;
    let layout_path = dir.path().join("layout.toml");
    let poses_path = dir.path().join("poses.csv");
    let out_path = dir.path().join("voltages.csv");
    crate::sim::layout_file::save_layout(layout, &layout_path)?;
    let poses = million_poses();
    crate::sim::csv_io::write_poses(&poses_path, &poses)?;
    let args = super::forward::Args {
        layout: super::common::LayoutSource {
            preset: None,
            layout: Some(layout_path),
        },
        quadrature: false,
        poses: poses_path.clone(),
        noise_dbw: None,
        seed: 1,
        out: out_path.clone(),
    };
    let forward_s = best_of(3, || super::forward::run(&args))?;
    let voltages = crate::sim::csv_io::read_numeric_rows(
        &out_path,
        &crate::sim::csv_io::voltage_header(8),
        &[],
    )?
    .values;
    let write_s = best_of(3, || {
        Ok(crate::sim::csv_io::write_voltages_flat(
            &out_path, 8, &voltages,
        )?)
    })?;
    let header: Vec<String> = crate::sim::csv_io::POSES_HEADER
        .iter()
        .map(|s| s.to_string())
        .collect();
    let read_s = best_of(3, || {
        black_box(crate::sim::csv_io::read_numeric_rows(
            &poses_path,
            &header,
            &[],
        )?);
        Ok(())
    })?;
    Ok(CsvFigures {
        forward_s,
        write_s,
        read_s,
    })
}

/// `emtsim bench --gui`: the workbench's frame times while a coil is dragged.
#[cfg(feature = "gui")]
fn gui_bench(args: &Args) -> Result<()> {
    use crate::gui::driver::{DragBench, median_p95_max, run_script};
    use crate::gui::plots::PlotTab;
    let Some(tab) = PlotTab::ALL
        .into_iter()
        .find(|t| t.label().eq_ignore_ascii_case(&args.tab))
    else {
        let names: Vec<String> = PlotTab::ALL
            .iter()
            .map(|t| t.label().to_lowercase())
            .collect();
        anyhow::bail!(
            "--tab: unknown tab '{}' (one of {})",
            args.tab,
            names.join(", ")
        );
    };
    let mut bench = DragBench::new(args.frames.max(10)).with_tab(tab);
    if let Some(name) = &args.gui_compare {
        use crate::gui::frame_budget::Variant;
        let Some(v) = Variant::from_name(name) else {
            let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
            anyhow::bail!(
                "--gui-compare: unknown variant '{name}' (one of {})",
                names.join(", ")
            );
        };
        bench = bench.comparing(v);
    }
    if args.census {
        bench = bench.with_census();
    }
    let (b, adapter) = run_script(bench, "emtsim workbench (benchmark)")?;
    if let Some(v) = b.variant() {
        return print_comparison(args, v, &b, &adapter);
    }
    if b.timed_out {
        anyhow::bail!("the first accuracy result did not arrive within 60 s");
    }
    let ms = |v: &[f64]| {
        let (m, p, x) = median_p95_max(v);
        (m * 1e3, p * 1e3, x * 1e3)
    };
    let (fm, fp, fx) = ms(&b.frame_intervals_s);
    let (um, up, ux) = ms(&b.ui_times_s);
    let (cm, cp, cx) = ms(&b.frame_cpu_s);
    let (lm, lp, lx) = ms(&b.latencies_s);
    let (sm, sp, _) = ms(&b.sweep_times_s);
    if args.json {
        super::common::print_json(&serde_json::json!({
            "adapter": adapter,
            "frames": b.frame_intervals_s.len(),
            "tab": tab.label().to_lowercase(),
            "frame_ms": {"median": super::common::json_num(fm), "p95": super::common::json_num(fp), "max": super::common::json_num(fx)},
            "ui_cpu_ms": {"median": super::common::json_num(um), "p95": super::common::json_num(up), "max": super::common::json_num(ux)},
            "frame_cpu_ms": {"median": super::common::json_num(cm), "p95": super::common::json_num(cp), "max": super::common::json_num(cx)},
            "edit_to_map_ms": {"median": super::common::json_num(lm), "p95": super::common::json_num(lp), "max": super::common::json_num(lx)},
            "sweep_ms": {"median": super::common::json_num(sm), "p95": super::common::json_num(sp)},
            "results_shown": b.sweep_times_s.len(),
            "edits": b.latencies_s.len(),
            "compute_threads": crate::gui::worker::compute_threads(),
        }))?;
    } else {
        println!("adapter: {adapter}; plots tab: {}", tab.label());
        println!(
            "coil 1 dragged for {} frames ({} edits, {} results shown)",
            b.frame_intervals_s.len(),
            b.latencies_s.len(),
            b.sweep_times_s.len()
        );
        println!(
            "frame time (start to start):   median {fm:.1} ms, p95 {fp:.1} ms, max {fx:.1} ms"
        );
        println!(
            "app UI code per frame:         median {um:.1} ms, p95 {up:.1} ms, max {ux:.1} ms"
        );
        println!(
            "eframe CPU per frame (no wait): median {cm:.1} ms, p95 {cp:.1} ms, max {cx:.1} ms"
        );
        println!(
            "edit to updated map:           median {lm:.0} ms, p95 {lp:.0} ms, max {lx:.0} ms"
        );
        println!(
            "accuracy sweep on the worker:  median {sm:.1} ms, p95 {sp:.1} ms ({} compute threads)",
            crate::gui::worker::compute_threads()
        );
    }
    Ok(())
}

/// `emtsim bench --gui --gui-compare`: the A and B frames' figures side by side.
#[cfg(feature = "gui")]
fn print_comparison(
    args: &Args,
    v: crate::gui::frame_budget::Variant,
    b: &crate::gui::driver::DragBench,
    adapter: &str,
) -> Result<()> {
    use crate::gui::driver::median_p95_max;
    let split = |values: &[f64], is_b: &[bool], want: bool| -> (f64, f64, usize) {
        let picked: Vec<f64> = values
            .iter()
            .zip(is_b)
            .filter(|&(_, &x)| x == want)
            .map(|(&t, _)| t)
            .collect();
        let (m, p, _) = median_p95_max(&picked);
        (m * 1e3, p * 1e3, picked.len())
    };
    type Figures = (f64, f64, usize);
    let rows: Vec<(&str, Figures, Figures)> = vec![
        (
            "frame time",
            split(&b.frame_intervals_s, &b.interval_is_b, false),
            split(&b.frame_intervals_s, &b.interval_is_b, true),
        ),
        (
            "eframe CPU",
            split(&b.frame_cpu_s, &b.cpu_is_b, false),
            split(&b.frame_cpu_s, &b.cpu_is_b, true),
        ),
    ];
    // CPU per frame of each thread group (load-independent: time on a CPU, not wall time).
    let frames = [rows[0].1.2.max(1) as f64, rows[0].2.2.max(1) as f64];
    let per_frame_ms = |k: usize, g: usize| b.thread_cpu[k].0[g] as f64 / 1e6 / frames[k];
    if args.json {
        let j = |x: (f64, f64, usize)| serde_json::json!({"median": super::common::json_num(x.0), "p95": super::common::json_num(x.1), "frames": x.2});
        let mut out = serde_json::json!({"adapter": adapter, "variant": v.name()});
        for (name, a, bb) in &rows {
            out[name.replace(' ', "_")] = serde_json::json!({"a": j(*a), "b": j(*bb)});
        }
        for (g, name) in crate::gui::frame_budget::THREAD_GROUPS.iter().enumerate() {
            out["cpu_ms_per_frame"][*name] = serde_json::json!({
                "a": super::common::json_num(per_frame_ms(0, g)),
                "b": super::common::json_num(per_frame_ms(1, g)),
            });
        }
        super::common::print_json(&out)?;
    } else {
        println!("adapter: {adapter}");
        println!(
            "A: the workbench as it is; B: {} (blocks of 20 frames, alternating)",
            v.name()
        );
        for (name, a, bb) in rows {
            println!(
                "{name:<11} A median {:.1} ms, p95 {:.1} ms ({} frames) | B median {:.1} ms, p95 {:.1} ms ({} frames) | B−A median {:+.1} ms",
                a.0,
                a.1,
                a.2,
                bb.0,
                bb.1,
                bb.2,
                bb.0 - a.0
            );
        }
        println!("CPU per frame by thread (time on a CPU, whatever the load):");
        for (g, name) in crate::gui::frame_budget::THREAD_GROUPS.iter().enumerate() {
            let (a, bb) = (per_frame_ms(0, g), per_frame_ms(1, g));
            println!(
                "  {name:<22} A {a:.2} ms | B {bb:.2} ms | B−A {:+.2} ms",
                bb - a
            );
        }
    }
    Ok(())
}

/// `emtsim bench --gui` in a build without the workbench.
#[cfg(not(feature = "gui"))]
fn gui_bench(_args: &Args) -> Result<()> {
    anyhow::bail!("this build has no workbench (built without the `gui` feature)")
}
