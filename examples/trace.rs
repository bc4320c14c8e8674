use emtsim::sim::*;
use emtsim::sim::pose_solver::*;
fn main() {
    let l = presets::preset("g").unwrap();
    let s = AccuracySweep::new(&l, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1).unwrap();
    let m = s.measured(80).unwrap();
    println!("U {:?}", m);
    let truth = s.volume.poses[80];
    let mut solver = PoseSolver::new(s.model(), &m, &truth, s.options).unwrap();
    for _ in 0..100 { let o = solver.step(); let (p,_n) = solver.current(); println!("{o:?} lam {:e} cost {:e} p {:?}", solver.lambda(), solver.cost(), p*1e3); }
}
