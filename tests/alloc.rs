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

#[test]
fn the_pool_serves_small_allocations_and_takes_them_back() {
    use armloop::alloc_count::{pool_allocations, use_pool};
    let (heap0, pool0) = (allocations(), pool_allocations());
    use_pool(true);
    let small: Vec<Box<[u8; 64]>> = (0..100).map(|i| Box::new([i as u8; 64])).collect();
    let mut grown: Vec<u8> = Vec::with_capacity(16);
    grown.extend_from_slice(&[7; 16]);
    grown.reserve(4096); // past a block: realloc moves it out of the pool, contents kept
    let big = vec![0u8; 4096]; // larger than a block: the system heap
    use_pool(false);
    assert_eq!(
        pool_allocations() - pool0,
        101,
        "100 boxes and the small Vec from the pool"
    );
    // `small`'s own buffer, the grown Vec and `big` came from the heap.
    assert_eq!(allocations() - heap0, 3);
    assert!(small
        .iter()
        .enumerate()
        .all(|(i, b)| b.iter().all(|x| *x == i as u8)));
    assert_eq!(&grown[..16], &[7; 16]);
    assert_eq!(big.len(), 4096);
    drop(small);
    // The blocks went back: a second round is served again without touching the heap.
    let heap1 = allocations();
    use_pool(true);
    let again: Vec<Box<u64>> = (0..50).map(Box::new).collect();
    use_pool(false);
    assert_eq!(allocations() - heap1, 1, "only the Vec of boxes itself");
    assert_eq!(again.iter().map(|b| **b).sum::<u64>(), 1225);
}
