//! Failure envelopes from peak strengths (thesis §3.2.4 Fig. 3.13, §3.5.2). Stresses are
//! compression positive, Pa.
//!
//! * Through the origin (the thesis: unconsolidated sand, negligible UCS): `σ₁ = b σ₃`, least
//!   squares `b = Σσ₁σ₃ / Σσ₃²`.
//! * Mohr–Coulomb with intercept: `σ₁ = a + b σ₃` by ordinary least squares; then
//!   `sin φ = (b − 1)/(b + 1)` and `c = a (1 − sin φ) / (2 cos φ)` (Jaeger, Cook & Zimmerman
//!   2007, *Fundamentals of Rock Mechanics* §4.5: `σ₁ = C₀ + σ₃ tan²(45° + φ/2)`,
//!   `C₀ = 2c cos φ / (1 − sin φ)`).
//! * True triaxial (σ₁, σ₂, σ₃): the Mogi–Coulomb criterion `τ_oct = a + b σ_m,2` with
//!   `τ_oct = ⅓√((σ₁−σ₂)² + (σ₂−σ₃)² + (σ₃−σ₁)²)` and `σ_m,2 = (σ₁+σ₃)/2` (Mogi 1971; linear
//!   form of Al-Ajmi & Zimmerman 2005, Int. J. Rock Mech. Min. Sci. 42:431, where
//!   `a = (2√2/3) c cos φ`, `b = (2√2/3) sin φ`, which recovers Mohr–Coulomb when σ₂ = σ₃).
//! * Modified Lade (Ewy 1999, SPE J. 4:373): `(I₁″)³/I₃″ = 27 + η` with
//!   `I₁″ = Σ(σᵢ + S)`, `I₃″ = Π(σᵢ + S)`, `S = c / tan φ`,
//!   `η = 4 tan²φ (9 − 7 sin φ)/(1 − sin φ)`. For a trial S the best η is the mean of
//!   `(I₁″)³/I₃″ − 27`; S minimises the scatter of that quantity (a 1-D search: a logarithmic
//!   scan then golden-section refinement); φ follows from η (η grows with φ) and c = S tan φ.
//!   Its R² is that of the predicted σ₁ (the criterion solved for σ₁ at each σ₂, σ₃).
//!
//! R² is the centred coefficient of determination `1 − SS_res / Σ(y − ȳ)²` for every fit,
//! including the one through the origin (so it can be negative when a line through the
//! origin is a poor model).

use serde::Serialize;

use crate::{AnalysisError, Result};

/// A fitted line `y = intercept + slope x`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    pub r_squared: f64,
    pub points: usize,
}

/// A Mohr–Coulomb envelope `σ₁ = a + b σ₃` with its strength parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MohrCoulomb {
    pub line: LineFit,
    /// Friction angle, degrees.
    pub friction_angle_deg: f64,
    /// Cohesion, Pa.
    pub cohesion: f64,
    /// Unconfined compressive strength `a`, Pa.
    pub ucs: f64,
}

/// A Mogi–Coulomb fit `τ_oct = a + b σ_m,2`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MogiCoulomb {
    pub line: LineFit,
    /// φ and c implied by `b = (2√2/3) sin φ`, `a = (2√2/3) c cos φ`; None if |b| ≥ 2√2/3.
    pub friction_angle_deg: Option<f64>,
    pub cohesion: Option<f64>,
}

/// One true-triaxial peak with its Mogi variables.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TruePeak {
    pub s1: f64,
    pub s2: f64,
    pub s3: f64,
    pub tau_oct: f64,
    pub sigma_m2: f64,
}

fn check_points(what: &'static str, pts: &[(f64, f64)], needed: usize) -> Result<()> {
    if pts.len() < needed {
        return Err(AnalysisError::TooFew {
            what,
            got: pts.len(),
            needed,
        });
    }
    for &(x, y) in pts {
        crate::check_finite("confining stress", x)?;
        crate::check_finite("peak stress", y)?;
    }
    Ok(())
}

fn r_squared(pts: &[(f64, f64)], slope: f64, intercept: f64) -> f64 {
    let n = pts.len() as f64;
    let mean = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let ss_tot: f64 = pts.iter().map(|p| (p.1 - mean).powi(2)).sum();
    let ss_res: f64 = pts
        .iter()
        .map(|p| (p.1 - intercept - slope * p.0).powi(2))
        .sum();
    if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else if ss_res == 0.0 {
        1.0
    } else {
        0.0
    }
}

/// Least-squares line through the origin of `(x, y)` points.
pub fn fit_through_origin(pts: &[(f64, f64)]) -> Result<LineFit> {
    check_points("envelope points", pts, 1)?;
    let sxx: f64 = pts.iter().map(|p| p.0 * p.0).sum();
    if sxx == 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "envelope points",
            reason: "every confining stress is zero",
        });
    }
    let sxy: f64 = pts.iter().map(|p| p.0 * p.1).sum();
    let slope = sxy / sxx;
    Ok(LineFit {
        slope,
        intercept: 0.0,
        r_squared: r_squared(pts, slope, 0.0),
        points: pts.len(),
    })
}

/// Ordinary least-squares line with intercept.
pub fn fit_line(pts: &[(f64, f64)]) -> Result<LineFit> {
    check_points("envelope points", pts, 2)?;
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "envelope points",
            reason: "all confining stresses are equal",
        });
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    Ok(LineFit {
        slope,
        intercept,
        r_squared: r_squared(pts, slope, intercept),
        points: pts.len(),
    })
}

fn mc_from_line(line: LineFit) -> Result<MohrCoulomb> {
    let b = line.slope;
    if b <= 1.0 {
        return Err(AnalysisError::OutOfRange {
            field: "envelope slope",
            value: b,
            min: 1.0,
            max: f64::INFINITY,
        });
    }
    let sin = (b - 1.0) / (b + 1.0);
    let phi = sin.asin();
    Ok(MohrCoulomb {
        line,
        friction_angle_deg: phi.to_degrees(),
        cohesion: line.intercept * (1.0 - sin) / (2.0 * phi.cos()),
        ucs: line.intercept,
    })
}

/// Envelope through the origin of `(σ₃, σ₁)` peaks (the thesis's Fig. 3.13), with the
/// friction angle it implies (c = 0).
pub fn envelope_through_origin(pts: &[(f64, f64)]) -> Result<MohrCoulomb> {
    mc_from_line(fit_through_origin(pts)?)
}

/// Mohr–Coulomb envelope with intercept from `(σ₃, σ₁)` peaks.
pub fn mohr_coulomb(pts: &[(f64, f64)]) -> Result<MohrCoulomb> {
    mc_from_line(fit_line(pts)?)
}

/// True-triaxial peaks `(σ₁, σ₂, σ₃)` with their Mogi variables, sorted by σ₃ then σ₂ (the
/// table behind a plot of peak strength against σ₂).
pub fn true_triaxial_peaks(peaks: &[(f64, f64, f64)]) -> Result<Vec<TruePeak>> {
    let mut out = Vec::with_capacity(peaks.len());
    for &(s1, s2, s3) in peaks {
        crate::check_finite("sigma1", s1)?;
        crate::check_finite("sigma2", s2)?;
        crate::check_finite("sigma3", s3)?;
        let tau = ((s1 - s2).powi(2) + (s2 - s3).powi(2) + (s3 - s1).powi(2)).sqrt() / 3.0;
        out.push(TruePeak {
            s1,
            s2,
            s3,
            tau_oct: tau,
            sigma_m2: 0.5 * (s1 + s3),
        });
    }
    out.sort_by(|a, b| a.s3.total_cmp(&b.s3).then(a.s2.total_cmp(&b.s2)));
    Ok(out)
}

/// Mogi–Coulomb fit `τ_oct = a + b σ_m,2` of true-triaxial peaks `(σ₁, σ₂, σ₃)`.
pub fn mogi_coulomb(peaks: &[(f64, f64, f64)]) -> Result<MogiCoulomb> {
    if peaks.len() < 2 {
        return Err(AnalysisError::TooFew {
            what: "true-triaxial peaks",
            got: peaks.len(),
            needed: 2,
        });
    }
    let tp = true_triaxial_peaks(peaks)?;
    let pts: Vec<(f64, f64)> = tp.iter().map(|p| (p.sigma_m2, p.tau_oct)).collect();
    let line = fit_line(&pts)?;
    let k = 2.0 * 2f64.sqrt() / 3.0;
    let sin = line.slope / k;
    let (phi, c) = if sin.abs() < 1.0 {
        let phi = sin.asin();
        (
            Some(phi.to_degrees()),
            Some(line.intercept / (k * phi.cos())),
        )
    } else {
        (None, None)
    };
    Ok(MogiCoulomb {
        line,
        friction_angle_deg: phi,
        cohesion: c,
    })
}

/// A modified-Lade fit of true-triaxial peaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModifiedLade {
    /// `S = c / tan φ`, Pa.
    pub s: f64,
    pub eta: f64,
    pub friction_angle_deg: f64,
    pub cohesion: f64,
    /// R² of the σ₁ the criterion predicts against the measured σ₁.
    pub r_squared: f64,
    pub points: usize,
}

fn lade_eta(phi: f64) -> f64 {
    let t = phi.tan();
    4.0 * t * t * (9.0 - 7.0 * phi.sin()) / (1.0 - phi.sin())
}

fn lade_lhs(p: (f64, f64, f64), s: f64) -> f64 {
    let (a, b, c) = (p.0 + s, p.1 + s, p.2 + s);
    let i1 = a + b + c;
    i1 * i1 * i1 / (a * b * c) - 27.0
}

/// Scatter of `(I₁″)³/I₃″ − 27` about its mean for a trial S, and that mean.
fn lade_scatter(peaks: &[(f64, f64, f64)], s: f64) -> (f64, f64) {
    let ys: Vec<f64> = peaks.iter().map(|&p| lade_lhs(p, s)).collect();
    let m = ys.iter().sum::<f64>() / ys.len() as f64;
    (
        ys.iter().map(|y| (y - m) * (y - m)).sum::<f64>() / (m * m).max(1e-300),
        m,
    )
}

/// The σ₁ at which the modified-Lade criterion `(S, η)` is met for given σ₂, σ₃.
pub fn lade_sigma1(s2: f64, s3: f64, s: f64, eta: f64) -> f64 {
    let lo0 = s2.max(s3);
    let f = |s1: f64| lade_lhs((s1, s2, s3), s) - eta;
    let (mut lo, mut hi) = (lo0, lo0 + (lo0 + s).abs().max(1.0));
    let mut guard = 0;
    while f(hi) < 0.0 && guard < 200 {
        lo = hi;
        hi = lo0 + 2.0 * (hi - lo0);
        guard += 1;
    }
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if f(m) < 0.0 {
            lo = m
        } else {
            hi = m
        }
        if hi - lo <= 1e-15 * hi.abs() {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Modified-Lade fit of true-triaxial peaks `(σ₁, σ₂, σ₃)`, compression positive, Pa.
pub fn modified_lade(peaks: &[(f64, f64, f64)]) -> Result<ModifiedLade> {
    if peaks.len() < 2 {
        return Err(AnalysisError::TooFew {
            what: "true-triaxial peaks",
            got: peaks.len(),
            needed: 2,
        });
    }
    let tp = true_triaxial_peaks(peaks)?;
    let scale = tp.iter().map(|p| p.s1.abs()).fold(0.0, f64::max);
    if scale == 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "true-triaxial peaks",
            reason: "all stresses are zero",
        });
    }
    // S must keep every σᵢ + S positive.
    let s_min = tp.iter().map(|p| -p.s3).fold(0.0, f64::max);
    let pts: Vec<(f64, f64, f64)> = tp.iter().map(|p| (p.s1, p.s2, p.s3)).collect();
    let cost = |s: f64| lade_scatter(&pts, s).0;
    let trial = |k: usize| s_min + scale * 10f64.powf(-6.0 + 7.0 * k as f64 / 280.0);
    let (mut best_k, mut best) = (0, f64::INFINITY);
    for k in 0..=280 {
        let c = cost(trial(k));
        if c < best {
            best = c;
            best_k = k;
        }
    }
    let (mut a, mut b) = (
        if best_k == 0 {
            s_min
        } else {
            trial(best_k - 1)
        },
        trial((best_k + 1).min(280)),
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (cost(x1), cost(x2));
    for _ in 0..200 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = cost(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = cost(x2);
        }
        if b - a <= 1e-14 * b.abs().max(1.0) {
            break;
        }
    }
    let s = 0.5 * (a + b);
    let eta = lade_scatter(&pts, s).1;
    if eta.is_nan() || eta <= 0.0 {
        return Err(AnalysisError::Degenerate {
            what: "true-triaxial peaks",
            reason: "no positive modified-Lade eta fits these peaks",
        });
    }
    // η(φ) increases from 0 at φ = 0 to ∞ at 90°.
    let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2 * (1.0 - 1e-12));
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if lade_eta(m) < eta { lo = m } else { hi = m }
    }
    let phi = 0.5 * (lo + hi);
    let pred: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (lade_sigma1(p.1, p.2, s, eta), p.0))
        .collect();
    let n = pred.len() as f64;
    let mean = pred.iter().map(|p| p.1).sum::<f64>() / n;
    let ss_tot: f64 = pred.iter().map(|p| (p.1 - mean).powi(2)).sum();
    let ss_res: f64 = pred.iter().map(|p| (p.1 - p.0).powi(2)).sum();
    Ok(ModifiedLade {
        s,
        eta,
        friction_angle_deg: phi.to_degrees(),
        cohesion: s * phi.tan(),
        r_squared: if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            1.0
        },
        points: pts.len(),
    })
}
