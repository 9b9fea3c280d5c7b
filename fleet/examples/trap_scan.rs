//! The trap test's successes (seeds of 100 reaching the goal within 300
//! steps) per scene, over pocket radii and busy noise gains: the evidence
//! behind `schema.noise_gain_busy` (docs/model.md "The busy noise gain").
//!
//! `cargo run --release --example trap_scan`

use fleet::trap::{self, SCENES};
use fleet_core::params::Params;

const RADII: [f32; 7] = [1.0, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0];
const GAINS: [u32; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 14, 20];

fn main() -> anyhow::Result<()> {
    let base = Params::builtin();
    let names: Vec<String> = SCENES.iter().map(|s| format!("{:?}+{}", s.team, s.offset)).collect();
    println!("| radius ft | gain | {} |", names.join(" | "));
    println!("|---|---|{}", "---|".repeat(SCENES.len()));
    for r in RADII {
        for k in GAINS {
            let g = trap::multiple(k);
            let s = trap::successes(r, &trap::with_busy_gain(&base, g))?;
            let cells: Vec<String> = s.iter().map(u32::to_string).collect();
            println!("| {r} | {g:.2} | {} |", cells.join(" | "));
        }
    }
    Ok(())
}
