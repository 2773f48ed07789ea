//! How long the URDF reader takes on the large files issue 18 names: the Panda with 10 000 and
//! 20 000 extra links, a 10 MB file, 50 000 joints and 100 000 nested elements. Each is loaded
//! or refused; the figure is the median of 5 runs, beside the shipped Panda as a reference
//! measured in the same sitting.
//!
//!     cargo bench -p armloop-urdf --bench urdf_load
use armloop_urdf::{parse, synthetic, Selection};
use std::time::Instant;

fn sel(base: &str, tip: &str) -> Selection {
    Selection {
        base: base.into(),
        tip: tip.into(),
        tool: None,
        locks: Vec::new(),
    }
}

fn main() {
    let panda = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/panda/panda.urdf"
    ))
    .expect("robots/panda/panda.urdf");
    let ten_mb = {
        // Links hung off the hand until the file passes 10 MB.
        let per = synthetic::with_extra_links("<robot></robot>", "panda_hand", 1).len();
        synthetic::with_extra_links(&panda, "panda_hand", 10_000_000 / per + 1)
    };
    let cases: Vec<(&str, String, Selection)> = vec![
        (
            "Panda (shipped)",
            panda.clone(),
            sel("panda_link0", "panda_hand"),
        ),
        (
            "Panda + 10 000 links",
            synthetic::with_extra_links(&panda, "panda_hand", 10_000),
            sel("panda_link0", "panda_hand"),
        ),
        (
            "Panda + 20 000 links",
            synthetic::with_extra_links(&panda, "panda_hand", 20_000),
            sel("panda_link0", "panda_hand"),
        ),
        ("10 MB file", ten_mb, sel("panda_link0", "panda_hand")),
        (
            "50 000 joints",
            synthetic::chain(50_000),
            sel("l0", "l50000"),
        ),
        (
            "100 000 nested elements",
            synthetic::nested(100_000),
            sel("l0", "l1"),
        ),
    ];
    println!("| file | size | result | median of 5 |");
    println!("|---|---|---|---|");
    for (name, text, s) in &cases {
        let mut times = Vec::new();
        let mut result = String::new();
        for _ in 0..5 {
            let t = Instant::now();
            let r = parse("bench.urdf", text, s);
            times.push(t.elapsed().as_secs_f64());
            result = match r {
                Ok(a) => format!("loaded, {} joints", a.dof()),
                Err(e) => format!("refused: {}", e.reason),
            };
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| {name} | {:.1} MB | {result} | {:.1} ms |",
            text.len() as f64 / 1e6,
            times[2] * 1e3
        );
    }
}
