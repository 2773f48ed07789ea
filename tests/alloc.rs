//! No heap allocation on the control path: 10⁴ controller steps (each law, f32 and f64) and
//! 10⁴ plant steps under a counting global allocator.
use armloop::sim::ScenarioController;
use armloop::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// thread-local `Cell` with a const initialiser, which itself never allocates.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded with the caller's layout, which the caller guarantees is valid.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System.alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: as for `dealloc`, and the caller guarantees `new_size` is valid.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|c| c.get())
}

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
