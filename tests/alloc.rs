//! No heap allocation on the control path: 10⁴ controller steps (each law, f32 and f64) and
//! 10⁴ plant steps under a counting global allocator.
use armloop::alloc_count::{this_thread as allocations, Counting};
use armloop::sim::ScenarioController;
use armloop::Scenario;

#[global_allocator]
static GLOBAL: Counting = Counting;

fn scenario(law: &str, precision: &str) -> Scenario {
    Scenario::parse(&format!(
        "duration = 10.0\n[jacobian_error]\nkind = \"scalar\"\nk = 0.6\n[controller]\nlaw = \"{law}\"\n\
         kp = [100.0, 100.0]\nkv = [20.0, 20.0]\nprecision = \"{precision}\"\n\
         [trajectory]\nkind = \"circle\"\ncenter = [0.0, 5.0]\nradius = 0.5\nperiod = 6.28\n\
         [start]\noffset = [0.3, -0.3]\n[noise]\nseed = 7\nx = 1e-4\nqdd = 1e-3\n"
    ))
    .unwrap()
}

fn steps_without_allocating<T: armloop_shared::Real>(law: &str, precision: &str) {
    let sc = scenario(law, precision);
    let mut plant = armloop::sim::plant(&sc).unwrap();
    let mut ctl = ScenarioController::<T>::new(&sc);
    // Warm up once: any lazy initialisation happens here, before the loop is measured.
    let m = plant.measure().unwrap();
    let (_, out) = ctl.step(&m);
    plant.advance(&out.tau).unwrap();
    let before = allocations();
    for _ in 0..10_000 {
        let m = plant.measure().unwrap();
        let (_, out) = ctl.step(&m);
        plant.advance(&out.tau).unwrap();
    }
    let during = allocations() - before;
    assert_eq!(
        during, 0,
        "{law}/{precision}: {during} allocations in 10^4 ticks"
    );
    assert_eq!(ctl.state().steps, 10_001);
}

#[test]
fn control_path_does_not_allocate() {
    for law in ["paper", "naive", "exact"] {
        steps_without_allocating::<f64>(law, "f64");
        steps_without_allocating::<f32>(law, "f32");
    }
    // The counter does count: a Vec allocates.
    let before = allocations();
    let v: Vec<u64> = Vec::with_capacity(4);
    assert!(allocations() > before && v.capacity() >= 4);
}
