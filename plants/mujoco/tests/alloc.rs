//! The MuJoCo plant's loop does not allocate after start-up: 10⁴ ticks of measure, gravity and
//! advance on the Panda under a counting global allocator, with MuJoCo's own allocator hooks
//! (`mju_user_malloc`, `mju_user_free`) counting every allocation its C side makes, and glibc's
//! bytes in use checked not to change. (MuJoCo works in the arena it allocated with the data.)
#![cfg(feature = "mujoco")]
use armloop_mujoco::{Integrator, ModelSource, MujocoArm, MujocoConfig};
use armloop_plant::Noise;
use armloop_rt::alloc_count::{this_thread as allocations, Counting};
use armloop_rt::plant_loop::Arm;
use armloop_shared::SVector;
use std::ffi::c_void;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// MuJoCo's allocations and frees, counted by the hooks below.
static MJ_MALLOCS: AtomicU64 = AtomicU64::new(0);
static MJ_FREES: AtomicU64 = AtomicU64::new(0);

extern "C" {
    fn aligned_alloc(align: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

/// MuJoCo's allocator with a count: 64-byte aligned as its own, the size rounded up to it.
extern "C" fn counting_malloc(size: usize) -> *mut c_void {
    MJ_MALLOCS.fetch_add(1, Ordering::Relaxed);
    #[allow(unsafe_code)]
    // SAFETY: 64 is a power of two and the size a multiple of it, as aligned_alloc requires.
    unsafe {
        aligned_alloc(64, size.div_ceil(64).max(1) * 64)
    }
}

extern "C" fn counting_free(p: *mut c_void) {
    MJ_FREES.fetch_add(1, Ordering::Relaxed);
    #[allow(unsafe_code)]
    // SAFETY: MuJoCo frees only what `counting_malloc` gave it: the hooks are installed before
    // anything of MuJoCo's is created in this process (the test binary has one test).
    unsafe {
        free(p)
    }
}

#[test]
fn ten_thousand_mujoco_ticks_allocate_nothing() {
    #[allow(unsafe_code)]
    // SAFETY: written once, before any MuJoCo call, while no other thread uses MuJoCo.
    unsafe {
        mujoco_rs::mujoco_c::mju_user_malloc =
            Some(counting_malloc as unsafe extern "C" fn(usize) -> *mut c_void);
        mujoco_rs::mujoco_c::mju_user_free =
            Some(counting_free as unsafe extern "C" fn(*mut c_void));
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf");
    let sel = armloop_urdf::Selection {
        base: "panda_link0".into(),
        tip: "panda_hand".into(),
        tool: None,
        locks: Vec::new(),
    };
    let u = armloop_urdf::load(&path, &sel).unwrap();
    let cfg = MujocoConfig {
        source: ModelSource::Urdf(std::fs::read_to_string(&path).unwrap()),
        joints: u.joints.iter().map(|j| j.name.clone()).collect(),
        base: u.base.clone(),
        body: u.joints.last().unwrap().links[0].clone(),
        site: u.tip.placement(),
        timestep: 1e-3,
        substeps: 1,
        integrator: Integrator::ImplicitFast,
        frictionloss: None,
        armature: None,
        damping: None,
        gravity: armloop_urdf::URDF_GRAVITY,
        limits: true,
        contact: None,
        qd_limit: 1e3,
    };
    let q0 = SVector::from([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let noise = Noise {
        seed: 3,
        q: 1e-4,
        xdd: 1e-3,
        ..Noise::default()
    };
    let mut arm = MujocoArm::<7, 6>::new(&cfg, 1e-3, &q0, noise).unwrap();
    // Warm up once.
    let m = arm.measure().unwrap();
    let g = arm.gravity(&m.q);
    arm.advance(&g).unwrap();
    let bytes = bytes_in_use;
    let (before, in_use) = (allocations(), bytes());
    let (mj_before, mj_free_before) = (mj(&MJ_MALLOCS), mj(&MJ_FREES));
    assert!(
        mj_before > 0,
        "the hooks saw none of the model's allocations"
    );
    for _ in 0..10_000 {
        let m = arm.measure().unwrap();
        let g = arm.gravity(&m.q);
        arm.advance(&g).unwrap();
    }
    assert_eq!(allocations() - before, 0, "Rust heap calls in the loop");
    assert_eq!(
        mj(&MJ_MALLOCS) - mj_before,
        0,
        "MuJoCo allocations in the loop"
    );
    assert_eq!(
        mj(&MJ_FREES) - mj_free_before,
        0,
        "MuJoCo frees in the loop"
    );
    assert_eq!(bytes(), in_use, "glibc's bytes in use changed");
}

fn mj(c: &AtomicU64) -> u64 {
    c.load(Ordering::Relaxed)
}
/// glibc's bytes in use (`mallinfo2().uordblks`).
fn bytes_in_use() -> usize {
    #[repr(C)]
    struct Mallinfo2 {
        arena: usize,
        ordblks: usize,
        smblks: usize,
        hblks: usize,
        hblkhd: usize,
        usmblks: usize,
        fsmblks: usize,
        uordblks: usize,
        fordblks: usize,
        keepcost: usize,
    }
    extern "C" {
        fn mallinfo2() -> Mallinfo2;
    }
    #[allow(unsafe_code)]
    // SAFETY: mallinfo2 takes no argument and returns a plain struct (glibc ≥ 2.33).
    let m = unsafe { mallinfo2() };
    let _ = (
        m.arena, m.ordblks, m.smblks, m.hblks, m.hblkhd, m.usmblks, m.fsmblks, m.fordblks,
        m.keepcost,
    );
    m.uordblks
}
