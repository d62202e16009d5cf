//! Time to pack the thesis's specimens by radius expansion to porosity 0.40:
//! the Table 2.1 cylinder (16,852 grains, 0.45 × 0.30 in) and the Apacking.dat cuboid
//! (21,459 grains, 7.62 × 7.62 × 11.43 mm), both of the Medium Ottawa bins 210/297/420/500 µm.
//!
//! Run once, release build: `cargo run --release -p sandpack-lab --example bench_pack`.
//! Optional arguments: `cylinder` or `cuboid` to run one; `by-class` for the thesis's
//! class-by-class growth. Floaters are removed with the default gap rule and reported with
//! the near-contact coordination and fabric.

use sandpack_lab::gsd::{Geometry, Gsd};
use sandpack_lab::specimen::{
    FloaterParams, GrowthOrder, PackingParams, SpecimenParams, make_specimen,
};
use std::time::Instant;

const IN: f64 = 0.0254;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let want = |name: &str| args.iter().all(|a| a == "by-class") || args.iter().any(|a| a == name);
    let by_class = args.iter().any(|a| a == "by-class");
    let sand =
        Gsd::from_bins(&sandpack_lab::gsd::MEDIUM_OTTAWA, 0.0).expect("Table 2.1 bins are valid");
    let cases = [
        (
            "cylinder",
            Geometry::Cylinder {
                height: 0.45 * IN,
                diameter: 0.30 * IN,
            },
        ),
        (
            "cuboid",
            Geometry::Cuboid {
                width_x: 0.30 * IN,
                width_y: 0.30 * IN,
                height: 0.45 * IN,
            },
        ),
    ];
    for (name, geometry) in cases {
        if !want(name) {
            continue;
        }
        let mut packing = PackingParams::new(geometry, 0.40, 1);
        if by_class {
            packing.growth = GrowthOrder::ByClass;
        }
        let params = SpecimenParams {
            packing,
            floaters: Some(FloaterParams::default()),
            material: None,
        };
        let t = Instant::now();
        let mut last_print = Instant::now();
        let s = make_specimen(&sand, &params, &mut |p| {
            if last_print.elapsed().as_secs_f64() > 5.0 {
                eprintln!(
                    "  {name}: {} {}/{} step {} porosity {:.4} wall stress {:.3e} Pa",
                    p.stage, p.stage_index, p.stage_count, p.step, p.porosity, p.wall_stress
                );
                last_print = Instant::now();
            }
        })
        .expect("packing succeeds");
        let secs = t.elapsed().as_secs_f64();
        let sum = &s.summary;
        let n = s.pack.len();
        let steps: u64 = sum.stages.iter().map(|x| x.steps).sum();
        let removed: u64 = sum.classes.iter().map(|c| c.removed).sum();
        println!(
            "{name}: {n} grains, {secs:.1} s, {steps} steps ({:.2e} particle-steps/s), \
             porosity {:.5}, max overlap/r {:.2e}, mean {:.2e}, Z {:.2}, max wall stress {:.3e} Pa, \
             fabric ratio {:.3}; floaters removed {} ({:.1} %); within gap {}: Z {:.2}, fabric ratio {:.3}; converged {}",
            n as f64 * steps as f64 / secs,
            sum.porosity,
            sum.overlap.max_over_radius,
            sum.overlap.mean_over_radius,
            sum.coordination_number,
            sum.wall_stresses
                .iter()
                .map(|w| w.stress)
                .fold(0.0, f64::max),
            sum.fabric_ratio,
            removed,
            100.0 * removed as f64 / (n as u64 + removed) as f64,
            sum.near_gap,
            sum.near_coordination_number,
            sum.near_fabric_ratio,
            sum.converged
        );
        for st in &sum.stages {
            println!(
                "    {:<16} {:>8.2} s {:>8} steps",
                st.name, st.seconds, st.steps
            );
        }
    }
}
