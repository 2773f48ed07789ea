//! The paper's 2-link arm as MJCF: point masses at the link ends, hinges about z, gravity
//! along −y, angles from the x-axis (q2 relative to link 1), as `armloop_shared::TwoLink`.
//!
//! MuJoCo needs a positive inertia on a moving body: each point mass gets a rotational inertia
//! of [`POINT_INERTIA`], which changes M by at most 2 × 10⁻¹² kg·m² (the conformance tests
//! state the bound they hold to).
use crate::source::numbers;
use armloop_shared::TwoLink;

/// The rotational inertia given to each point mass, kg·m².
pub const POINT_INERTIA: f64 = 1e-12;

/// The arm's MJCF, with a body `link1`, `link2`, joints `q1`, `q2` and the task body `tip`
/// (the end of link 2). Friction is the plant's own (`damping`, `frictionloss`), not written.
pub fn mjcf(arm: &TwoLink<f64>) -> String {
    let i = numbers(&[POINT_INERTIA; 3]);
    format!(
        "<mujoco model=\"two_link\"><option gravity=\"{g}\"/><worldbody><body name=\"base\">\
         <body name=\"link1\"><joint name=\"q1\" type=\"hinge\" axis=\"0 0 1\"/>\
         <inertial pos=\"{l1} 0 0\" mass=\"{m1}\" diaginertia=\"{i}\"/>\
         <body name=\"link2\" pos=\"{l1} 0 0\"><joint name=\"q2\" type=\"hinge\" axis=\"0 0 1\"/>\
         <inertial pos=\"{l2} 0 0\" mass=\"{m2}\" diaginertia=\"{i}\"/>\
         <body name=\"tip\" pos=\"{l2} 0 0\"/></body></body></body></worldbody></mujoco>",
        g = numbers(&[0.0, -arm.g, 0.0]),
        l1 = arm.l1,
        l2 = arm.l2,
        m1 = arm.m1,
        m2 = arm.m2,
    )
}
