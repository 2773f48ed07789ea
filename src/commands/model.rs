//! `armloop model`: a serial arm read from a URDF.
use super::CliError;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `armloop model`.
#[derive(Args)]
pub(crate) struct ModelArgs {
    /// The URDF file.
    urdf: PathBuf,
    /// The base link.
    #[arg(long)]
    base: String,
    /// The tip link (the task frame).
    #[arg(long)]
    tip: String,
    /// A tool offset from the tip link, m: x,y,z.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_negative_numbers = true
    )]
    tool: Option<Vec<f64>>,
    /// The tool's orientation on the tip link, URDF roll,pitch,yaw, rad.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_negative_numbers = true
    )]
    tool_rpy: Option<Vec<f64>>,
    /// Gravity in the base frame, m/s²: x,y,z (default 0,0,-9.81).
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_negative_numbers = true
    )]
    gravity: Option<Vec<f64>>,
    /// Write the chain as Rust source on stdout.
    #[arg(long)]
    rust: bool,
}

/// `armloop model`.
pub(crate) fn run(a: ModelArgs) -> Result<(), CliError> {
    let ModelArgs {
        urdf,
        base,
        tip,
        tool,
        tool_rpy,
        gravity,
        rust,
    } = a;
    model(&urdf, base, tip, tool, tool_rpy, gravity, rust)
}

/// `armloop model`: one line and exit code 2 for a bad file.
fn model(
    urdf: &Path,
    base: String,
    tip: String,
    tool: Option<Vec<f64>>,
    tool_rpy: Option<Vec<f64>>,
    gravity: Option<Vec<f64>>,
    rust: bool,
) -> Result<(), CliError> {
    let finite3 = |v: &Option<Vec<f64>>, name: &str| match v {
        Some(v) if v.len() != 3 || !v.iter().all(|x| x.is_finite()) => Err(CliError::input(
            format!("--{name} needs three finite numbers"),
        )),
        Some(v) => Ok(Some([v[0], v[1], v[2]])),
        None => Ok(None),
    };
    let (tool, rpy, gravity) = (
        finite3(&tool, "tool")?,
        finite3(&tool_rpy, "tool-rpy")?,
        finite3(&gravity, "gravity")?.unwrap_or(armloop_urdf::URDF_GRAVITY),
    );
    let tool = (tool.is_some() || rpy.is_some()).then(|| {
        armloop_shared::FrameSpec::from_placement(&armloop_urdf::pose_placement(
            tool.unwrap_or([0.0; 3]),
            rpy.unwrap_or([0.0; 3]),
        ))
    });
    let sel = armloop_urdf::Selection {
        base,
        tip,
        tool,
        locks: Vec::new(),
    };
    let arm = armloop_urdf::load(urdf, &sel).map_err(CliError::input)?;
    if rust {
        // The consts must build a chain: check it here, not on the target.
        chain_check(&arm, gravity, false)?;
        print!("{}", arm.to_rust(gravity));
        return Ok(());
    }
    println!(
        "{} ({}): {} joints from `{}` to `{}`",
        arm.robot,
        arm.file,
        arm.dof(),
        arm.base,
        arm.tip_link
    );
    println!(
        "| joint | kind | axis | mass kg | com m | limits (rad or m; rad/s; N·m) | links merged |"
    );
    println!("|---|---|---|---|---|---|---|");
    for j in &arm.joints {
        let p = &j.spec;
        println!(
            "| {} | {:?} | {:?} | {:.4} | {:.4?} | [{:.3}, {:.3}]; {:.3}; {:.1} | {} |",
            j.name,
            p.kind,
            p.axis,
            p.mass,
            p.com,
            p.limits.lower,
            p.limits.upper,
            p.limits.velocity,
            p.limits.effort,
            j.links.join(", ")
        );
    }
    if !arm.locked.is_empty() {
        println!("locked: {:?}", arm.locked);
    }
    println!("tip in the last joint's frame: {:?}", arm.tip.pos);
    chain_check(&arm, gravity, true)
}

/// Builds the chain of `arm` (validation of every spec, M(0) positive definite) and, with
/// `print`, prints M(0).
fn chain_check(
    arm: &armloop_urdf::UrdfArm,
    gravity: [f64; 3],
    print: bool,
) -> Result<(), CliError> {
    fn show<const N: usize>(
        arm: &armloop_urdf::UrdfArm,
        g: [f64; 3],
        print: bool,
    ) -> Result<(), CliError> {
        use armloop_shared::Dynamics;
        let chain = arm.chain::<N>(g).map_err(CliError::input)?;
        if print {
            let m = chain.mass_matrix(&armloop_shared::SVector::zeros());
            println!("M(q = 0), kg·m²:");
            for r in 0..N {
                let row: Vec<String> = (0..N).map(|c| format!("{:9.4}", m[(r, c)])).collect();
                println!("  [{}]", row.join(" "));
            }
        }
        Ok(())
    }
    match arm.dof() {
        1 => show::<1>(arm, gravity, print),
        2 => show::<2>(arm, gravity, print),
        3 => show::<3>(arm, gravity, print),
        4 => show::<4>(arm, gravity, print),
        5 => show::<5>(arm, gravity, print),
        6 => show::<6>(arm, gravity, print),
        7 => show::<7>(arm, gravity, print),
        8 => show::<8>(arm, gravity, print),
        n => Err(CliError::input(format!(
            "{}: {n} joints: at most {} fit the wire messages",
            arm.file,
            armloop_shared::msg::MAX_JOINTS
        ))),
    }
}
