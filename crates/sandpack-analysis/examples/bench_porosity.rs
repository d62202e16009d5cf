//! Benchmark: porosity map of the shared seed pack (21,459 spheres, `x y z r` lines, gzip),
//! on a vertical slice through the centre with the thesis's measurement cube (5 r_max) at a
//! spacing of r_max, plus the whole-specimen porosity (the file's README gives 0.40007).
//!
//! Run: `cargo run --release -p sandpack-analysis --example bench_porosity -- <seed_pack.txt.gz>`
//! (`RAYON_NUM_THREADS=1` for the single-thread figure).

use std::io::{BufRead, BufReader};
use std::time::Instant;

use sandpack_analysis::Axis;
use sandpack_analysis::porosity::{PorosityIndex, SliceSpec};
use sandpack_pack::{Boundary, Pack};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: bench_porosity <seed_pack.txt.gz>")?;
    let file = std::fs::File::open(&path)?;
    let reader: Box<dyn BufRead> = if path.ends_with(".gz") {
        Box::new(BufReader::new(flate2::read::GzDecoder::new(file)))
    } else {
        Box::new(BufReader::new(file))
    };
    let (mut centres, mut radii) = (Vec::new(), Vec::new());
    for line in reader.lines() {
        let line = line?;
        let v: Vec<f64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        if v.len() == 4 {
            centres.push([v[0], v[1], v[2]]);
            radii.push(v[3]);
        }
    }
    let pack = Pack::new(centres, radii)?;
    let boundary = Boundary {
        lo: [-3.81e-3, -3.81e-3, -5.715e-3],
        hi: [3.81e-3, 3.81e-3, 5.715e-3],
    };
    let r_max = pack.r_max();
    println!(
        "{} spheres, r_max {:.1} µm, {} threads",
        pack.len(),
        r_max * 1e6,
        rayon::current_num_threads()
    );

    let t = Instant::now();
    let index = PorosityIndex::new(&pack)?;
    let t_index = t.elapsed();
    let whole = index.box_porosity(boundary.lo, boundary.hi)?;
    println!(
        "index (cells + {} lenses): {:.1} ms; specimen porosity {:.5} (lens volume {:.3e} of the solid)",
        index.lens_count(),
        t_index.as_secs_f64() * 1e3,
        whole.porosity,
        whole.lens_volume / whole.solid_volume
    );

    let spec = SliceSpec {
        normal: Axis::Y,
        position: 0.0,
        cube_side: 5.0 * r_max,
        spacing: r_max,
    };
    let mut best = f64::INFINITY;
    let mut map = None;
    for _ in 0..3 {
        let t = Instant::now();
        let m = index.map(&boundary, &spec)?;
        best = best.min(t.elapsed().as_secs_f64());
        map = Some(m);
    }
    let map = map.expect("three runs");
    let n = map.porosity.len();
    let mean = map.porosity.iter().sum::<f64>() / n as f64;
    let (lo, hi) = map
        .porosity
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &p| {
            (a.min(p), b.max(p))
        });
    println!(
        "map {} × {} cubes (side {:.3} mm): best of 3 {:.2} ms ({:.1} µs per cube); porosity mean {:.4}, range {:.4}–{:.4}",
        map.u.len(),
        map.v.len(),
        spec.cube_side * 1e3,
        best * 1e3,
        best * 1e6 / n as f64,
        mean,
        lo,
        hi
    );
    Ok(())
}
