//! Wire messages between the plant and controller processes.
//!
//! Both are `#[repr(C)]`, fixed-size, `Copy`, with no pointers, so they can live in shared
//! memory as they are. With the `ipc` feature they derive iceoryx2's `ZeroCopySend` and carry
//! an explicit type name with a layout version; firmware builds leave the feature off and never
//! see iceoryx2. The layout is for the 2-joint arm; a change of layout must change the version
//! in the type name, so that two processes of different versions refuse to connect.
//!
//! [`PlantState`] (128 bytes, 8-byte aligned), published by the plant at every tick:
//!
//! | offset | field | type | unit |
//! |---|---|---|---|
//! | 0 | `seq` | u64 | tick index k |
//! | 8 | `publish_ns` | u64 | CLOCK_MONOTONIC at publish, ns |
//! | 16 | `t` | f64 | simulated time, s |
//! | 24 | `q` | [f64; 2] | rad |
//! | 40 | `qd` | [f64; 2] | rad/s |
//! | 56 | `qdd` | [f64; 2] | rad/s², under the previous command |
//! | 72 | `x` | [f64; 2] | m |
//! | 88 | `xd` | [f64; 2] | m/s |
//! | 104 | `xdd` | [f64; 2] | m/s², under the previous command |
//! | 120 | `flags` | u32 | [`PlantState::SAFE_STOP`], [`PlantState::END`] |
//! | 124 | `reserved` | u32 | 0 |
//!
//! [`TorqueCommand`] (40 bytes, 8-byte aligned), published by the controller in answer:
//!
//! | offset | field | type | unit |
//! |---|---|---|---|
//! | 0 | `seq` | u64 | the `PlantState::seq` it answers |
//! | 8 | `tau` | [f64; 2] | N·m |
//! | 24 | `compute_ns` | u64 | controller step time, ns |
//! | 32 | `flags` | u16 | the controller's `Flags` bits |
//! | 34 | `error` | u16 | `StepError` code, 0 for none |
//! | 36 | `reserved` | u32 | 0 |
#![allow(unsafe_code)] // The ZeroCopySend derive emits `unsafe impl`; see the SAFETY note below.

use crate::Measurement;
#[cfg(feature = "ipc")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

// SAFETY (for the derived `unsafe impl ZeroCopySend`): both types are `#[repr(C)]`, contain
// only integers and floats (no pointers, no references, no `Drop`), and are `'static`, which
// is what iceoryx2 requires of a type that is read in place from another process's memory.

/// The plant's state at one tick.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(iceoryx2_bb_derive_macros::ZeroCopySend),
    type_name("armloop.PlantState.v1")
)]
pub struct PlantState {
    /// Tick index k.
    pub seq: u64,
    /// CLOCK_MONOTONIC when the sample was published, ns.
    pub publish_ns: u64,
    /// Simulated time, s.
    pub t: f64,
    /// Joint angles, rad.
    pub q: [f64; 2],
    /// Joint velocities, rad/s.
    pub qd: [f64; 2],
    /// Joint accelerations under the previous command, rad/s².
    pub qdd: [f64; 2],
    /// End-effector position, m.
    pub x: [f64; 2],
    /// End-effector velocity, m/s.
    pub xd: [f64; 2],
    /// End-effector acceleration under the previous command, m/s².
    pub xdd: [f64; 2],
    /// [`PlantState::SAFE_STOP`] | [`PlantState::END`].
    pub flags: u32,
    /// Zero.
    pub reserved: u32,
}

/// The controller's answer to one [`PlantState`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(iceoryx2_bb_derive_macros::ZeroCopySend),
    type_name("armloop.TorqueCommand.v1")
)]
pub struct TorqueCommand {
    /// The `seq` of the state this answers.
    pub seq: u64,
    /// Joint torques, N·m.
    pub tau: [f64; 2],
    /// Time the controller step took, ns.
    pub compute_ns: u64,
    /// The controller's flag bits.
    pub flags: u16,
    /// The controller's error code (0: none).
    pub error: u16,
    /// Zero.
    pub reserved: u32,
}

const _: () = assert!(core::mem::size_of::<PlantState>() == 128);
const _: () = assert!(core::mem::size_of::<TorqueCommand>() == 40);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);

impl PlantState {
    /// The plant is in its safe stop (commands are ignored until re-armed).
    pub const SAFE_STOP: u32 = 1 << 0;
    /// The last sample of the run: the controller should exit.
    pub const END: u32 = 1 << 1;

    /// The message for measurement `m` at tick `seq`.
    pub fn new(seq: u64, publish_ns: u64, m: &Measurement<f64, 2, 2>, flags: u32) -> Self {
        let a = |v: &crate::SVector<f64, 2>| [v[0], v[1]];
        Self {
            seq,
            publish_ns,
            t: m.t,
            q: a(&m.q),
            qd: a(&m.qd),
            qdd: a(&m.qdd),
            x: a(&m.x),
            xd: a(&m.xd),
            xdd: a(&m.xdd),
            flags,
            reserved: 0,
        }
    }

    /// The measurement it carries (bit-exact).
    pub fn measurement(&self) -> Measurement<f64, 2, 2> {
        let v = |a: [f64; 2]| crate::SVector::<f64, 2>::new(a[0], a[1]);
        Measurement {
            t: self.t,
            q: v(self.q),
            qd: v(self.qd),
            qdd: v(self.qdd),
            x: v(self.x),
            xd: v(self.xd),
            xdd: v(self.xdd),
        }
    }
}
