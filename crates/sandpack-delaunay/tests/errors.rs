//! Invalid input is reported, never a panic: too few points, NaN/∞, out-of-range coordinates,
//! duplicates (both indices, with −0.0 equal to 0.0), and coplanar or collinear sets. No
//! tolerance is involved: each case is decided exactly.

use sandpack_delaunay::{DelaunayError, MAX_COORDINATE, tetrahedralize};

fn tetra() -> Vec<[f64; 3]> {
    vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ]
}

#[test]
fn too_few() {
    for n in 0..4 {
        assert_eq!(
            tetrahedralize(&tetra()[..n]),
            Err(DelaunayError::TooFewPoints { n })
        );
    }
}

#[test]
fn non_finite() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut p = tetra();
        p.push([0.5, bad, 0.5]);
        match tetrahedralize(&p) {
            Err(DelaunayError::NotFinite { index: 4, value }) => {
                assert!(value.is_nan() == bad.is_nan())
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn out_of_range() {
    let mut p = tetra();
    p[2][1] = -2.0 * MAX_COORDINATE;
    assert!(matches!(
        tetrahedralize(&p),
        Err(DelaunayError::OutOfRange { index: 2, .. })
    ));
}

#[test]
fn duplicates() {
    let mut p = tetra();
    p.push([0.2, 0.2, 0.2]);
    p.push([1.0, 0.0, 0.0]);
    assert_eq!(
        tetrahedralize(&p),
        Err(DelaunayError::DuplicatePoint {
            first: 1,
            second: 5
        })
    );
    let mut q = tetra();
    q.push([-0.0, 0.0, -0.0]);
    assert_eq!(
        tetrahedralize(&q),
        Err(DelaunayError::DuplicatePoint {
            first: 0,
            second: 4
        })
    );
}

#[test]
fn coplanar_and_collinear() {
    let plane: Vec<[f64; 3]> = (0..50)
        .map(|i| {
            let (x, y) = ((i % 7) as f64 * 0.25, (i / 7) as f64 * 0.5);
            // The tilted plane x + 2y − z = 1, exact in f64 for these values.
            [x, y, x + 2.0 * y - 1.0]
        })
        .collect();
    assert_eq!(tetrahedralize(&plane), Err(DelaunayError::AllCoplanar));
    let line: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 2.0 * i as f64, 3.0]).collect();
    assert_eq!(tetrahedralize(&line), Err(DelaunayError::AllCoplanar));
    // One point off the plane is enough.
    let mut almost = plane.clone();
    almost.push([0.1, 0.1, 5.0]);
    tetrahedralize(&almost).unwrap().validate().unwrap();
}
