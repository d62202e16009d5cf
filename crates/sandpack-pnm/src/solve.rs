//! Kirchhoff solves of the control-sphere network for the 58 directions (docs/physics.md §10.5;
//! thesis `F_Gen.m`, `G_Gen.m` and the loop of `Perm_Pack_Sphere.m`).
//!
//! For region `a` and its opposite `b`: `+P` on the pores of the shell in `a`, `−P` on those in
//! `b`, no flux elsewhere; at every other pore `Σ_j g_ij (p_i − p_j) = 0`. With `P = G L / 2`,
//! `L = 2 R_cv` and `G` the nominal gradient (the thesis's `dPdL`), the effective conductance
//! is `C = (|Q_in| + |Q_out|) / (2 · 2P)` and the directional permeability
//! `K = C μ L / A`, `A = Ω_a R_cv²` the area of the inlet region (the thesis's `Area(lat)`).
//!
//! Structure used: every direction's matrix lives on one sparsity pattern, the control
//! sphere's graph Laplacian, with Dirichlet and excluded pores turned into identity rows
//! (their couplings stored as explicit zeros). One symbolic Cholesky analysis serves all
//! directions, on a geometric nested-dissection ordering of the pores (on the seed pack,
//! 23,257 pores: nnz(L) 3.21 M against 3.37 M for faer's AMD, same factorisation time within
//! the noise of a shared machine; Jacobi-PCG to 1e-12 took 2.4× as long as Cholesky); each direction does a numeric factorisation and one solve. Opposite
//! regions give the same problem with `P → −P`, so 29 solves give all 58 values exactly (the
//! mirrored flux and gradient vectors are the negatives). Directions run in parallel with
//! rayon, each solve sequential inside, so results do not depend on the thread count.
//!
//! Beyond the thesis (docs/physics.md §10.6): for each direction the volume-averaged flux vector
//! `q̄ = (1/V) Σ_throats q_ij (x_j − x_i)` (m/s) and the mean pressure gradient, from a least-
//! squares fit `p ≈ p₀ + ∇p·(x − c)` over the active shell pores (the discrete form of
//! `⟨∇p⟩ = (1/V) ∮ p n dS`, exact for a homogeneous continuum under any boundary condition).
//! `V = 4/3 π R_cv³` (the pores tile the control sphere). The fluid enters and leaves over a
//! shell of thickness `t`, not on the surface, so the absolute scale of the tensor carries a
//! bias of order `t/R_cv` (≈ 10 % low on a cubic lattice with `t = 1.5a`, `R_cv = 12a`;
//! averaging over the ball of the mean shell radius instead gives ≈ 9 % high); principal
//! ratios and directions are not affected.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::regions::{N_REGIONS, Region, equal_area_lower, region_of, regions};
use crate::{ControlVolume, Network, PnmError};

/// Linear solver for the Kirchhoff systems.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// Sparse Cholesky (faer, nested-dissection ordering), one symbolic analysis for all
    /// directions.
    #[default]
    Cholesky,
    /// Jacobi-preconditioned conjugate gradients to the relative residual `tol`.
    JacobiPcg { tol: f64, max_iter: usize },
    /// One Cholesky factorisation of the whole control-sphere Laplacian (weakly grounded)
    /// preconditions conjugate gradients on every direction's system, all directions advanced
    /// together (one multi-right-hand-side triangular solve per iteration), to the relative
    /// residual `tol`.
    SharedPcg { tol: f64, max_iter: usize },
}

impl SolverKind {
    /// The shared-factor solver at the tolerance the benchmarks use (mass balance ~1e-10).
    pub const SHARED_PCG: SolverKind = SolverKind::SharedPcg {
        tol: 1e-10,
        max_iter: 2_000,
    };
}

/// Physical parameters of the solves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveOptions {
    /// Dynamic viscosity μ, Pa·s (thesis: 0.001).
    pub viscosity_pa_s: f64,
    /// Nominal pressure gradient G = ΔP / L, Pa/m (thesis `dPdL` = 1500). The results are
    /// linear in it; it only sets the scale of pressures and flows.
    pub pressure_gradient_pa_per_m: f64,
    pub solver: SolverKind,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            viscosity_pa_s: 1.0e-3,
            pressure_gradient_pa_per_m: 1500.0,
            solver: SolverKind::Cholesky,
        }
    }
}

/// One directional value: inlet region, its opposite outlet, flows and permeability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectionResult {
    pub region: Region,
    /// Region at −P.
    pub outlet_region: usize,
    /// Equal-area lower-hemisphere coordinates of the axis (see `regions::equal_area_lower`).
    pub equal_area: [f64; 2],
    /// Dirichlet pores connected to both reservoirs.
    pub inlet_pores: usize,
    pub outlet_pores: usize,
    /// Pores of the control sphere not connected to both inlet and outlet (left out).
    pub excluded_pores: usize,
    /// Flow entering through the inlet pores and leaving through the outlet pores, m³/s.
    pub inflow_m3_per_s: f64,
    pub outflow_m3_per_s: f64,
    /// `|Q_in − Q_out| / max(|Q_in|, |Q_out|)`.
    pub imbalance: f64,
    /// `(|Q_in| + |Q_out|) / (2 ΔP)`, m³/(Pa·s).
    pub conductance_m3_per_pa_s: f64,
    /// Thesis length `L = 2 R_cv`, m, and inlet area `A = Ω R_cv²`, m².
    pub length_m: f64,
    pub area_m2: f64,
    /// Directional permeability `C μ L / A`, m².
    pub k_m2: f64,
    /// Volume-averaged Darcy flux vector, m/s.
    pub mean_flux_m_per_s: [f64; 3],
    /// Mean of −∇p over the control sphere, Pa/m.
    pub mean_neg_grad_pa_per_m: [f64; 3],
    /// `false` for the 29 values obtained from the opposite region's solve by `P → −P`.
    pub solved: bool,
}

/// All 58 directional values of one network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectionalResults {
    pub directions: Vec<DirectionResult>,
    /// Pores of the network inside the control sphere.
    pub pores_in_cv: usize,
    /// Throats with both pores inside and conductance > 0.
    pub open_throats: usize,
    /// Pores of the shell (within `shell` of the surface).
    pub shell_pores: usize,
    /// Pores inside the control sphere with no open throat.
    pub isolated_pores: usize,
    /// Largest `imbalance` over the directions.
    pub max_imbalance: f64,
    /// Seconds for the symbolic analysis and for the solves.
    pub symbolic_s: f64,
    pub solves_s: f64,
    /// Conjugate-gradient iterations of the shared-factor solver (0 for the others).
    pub iterations: usize,
}

/// The pressure field of one direction, for visualisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowField {
    pub inlet_region: usize,
    /// Pressure of each network pore, Pa (NaN outside the control sphere or excluded).
    pub pressure_pa: Vec<f64>,
    /// Flow through each network throat from its first to its second pore, m³/s (0 when not
    /// part of the solve).
    pub flow_m3_per_s: Vec<f64>,
}

/// One direction's solve: the role of every pore, the unit potential, the excluded count.
type Solved = (Vec<Role>, Vec<f64>, usize);

#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Free,
    Fixed,
    Excluded,
}

/// The control-sphere restriction of a network, with the shared matrix pattern.
struct Problem<'a> {
    net: &'a Network,
    cv: ControlVolume,
    /// Network pore index of each local pore.
    global: Vec<usize>,
    /// Local throats: (a, b, g, network throat index).
    throats: Vec<(usize, usize, f64, usize)>,
    comp: Vec<usize>,
    n_comp: usize,
    region_pores: Vec<Vec<usize>>,
    /// Lower-triangular CSC pattern: diagonal slot of each column, slot of each throat.
    pattern: SymbolicSparseColMat<usize>,
    diag_slot: Vec<usize>,
    throat_slot: Vec<usize>,
    isolated: usize,
}

fn find(p: &mut [usize], mut i: usize) -> usize {
    while p[i] != i {
        p[i] = p[p[i]];
        i = p[i];
    }
    i
}

impl<'a> Problem<'a> {
    fn new(net: &'a Network, cv: &ControlVolume) -> Result<Self, PnmError> {
        net.validate()?;
        let dist = |p: [f64; 3]| {
            ((p[0] - cv.centre[0]).powi(2)
                + (p[1] - cv.centre[1]).powi(2)
                + (p[2] - cv.centre[2]).powi(2))
            .sqrt()
        };
        let mut local = vec![usize::MAX; net.pore_pos.len()];
        let mut global = Vec::new();
        for (i, &p) in net.pore_pos.iter().enumerate() {
            if dist(p) <= cv.radius {
                local[i] = global.len();
                global.push(i);
            }
        }
        let n = global.len();
        let mut throats = Vec::new();
        for (k, &(a, b)) in net.throats.iter().enumerate() {
            let (la, lb) = (local[a as usize], local[b as usize]);
            let g = net.conductance[k];
            if la != usize::MAX && lb != usize::MAX && g > 0.0 {
                throats.push((la.min(lb), la.max(lb), g, k));
            }
        }
        // Connected components of the open graph.
        let mut parent: Vec<usize> = (0..n).collect();
        let mut degree = vec![0usize; n];
        for &(a, b, _, _) in &throats {
            degree[a] += 1;
            degree[b] += 1;
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
        let mut comp_id = vec![usize::MAX; n];
        let mut comp = vec![0; n];
        let mut n_comp = 0;
        for (i, c) in comp.iter_mut().enumerate() {
            let r = find(&mut parent, i);
            if comp_id[r] == usize::MAX {
                comp_id[r] = n_comp;
                n_comp += 1;
            }
            *c = comp_id[r];
        }
        let isolated = degree.iter().filter(|&&d| d == 0).count();
        // Shell pores by region.
        let mut region_pores = vec![Vec::new(); N_REGIONS];
        let mut shell_n = 0usize;
        for (l, &gi) in global.iter().enumerate() {
            let p = net.pore_pos[gi];
            let r = dist(p);
            if r >= cv.radius - cv.shell {
                let d = [
                    p[0] - cv.centre[0],
                    p[1] - cv.centre[1],
                    p[2] - cv.centre[2],
                ];
                if let Some(reg) = region_of(d) {
                    region_pores[reg].push(l);
                    shell_n += 1;
                }
            }
        }
        for (reg, v) in region_pores.iter().enumerate() {
            if v.is_empty() {
                return Err(PnmError::EmptyRegion {
                    region: reg,
                    shell_pores: shell_n,
                });
            }
        }
        // Pattern: column j holds the diagonal, then rows i > j of throats (j, i), sorted.
        let mut cols: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (t, &(a, b, _, _)) in throats.iter().enumerate() {
            cols[a].push((b, t));
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(n + throats.len());
        let mut diag_slot = vec![0; n];
        let mut throat_slot = vec![0; throats.len()];
        col_ptr.push(0);
        for (j, c) in cols.iter_mut().enumerate() {
            c.sort_unstable();
            diag_slot[j] = row_idx.len();
            row_idx.push(j);
            for &(i, t) in c.iter() {
                // Parallel throats between one pair share a slot; their values add.
                if *row_idx.last().unwrap_or(&usize::MAX) == i {
                    throat_slot[t] = row_idx.len() - 1;
                } else {
                    throat_slot[t] = row_idx.len();
                    row_idx.push(i);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Ok(Problem {
            net,
            cv: *cv,
            global,
            throats,
            comp,
            n_comp,
            region_pores,
            pattern,
            diag_slot,
            throat_slot,
            isolated,
        })
    }

    fn roles(&self, inlet: usize, outlet: usize) -> (Vec<Role>, Vec<f64>, usize) {
        let n = self.global.len();
        let mut has_in = vec![false; self.n_comp];
        let mut has_out = vec![false; self.n_comp];
        for &l in &self.region_pores[inlet] {
            has_in[self.comp[l]] = true;
        }
        for &l in &self.region_pores[outlet] {
            has_out[self.comp[l]] = true;
        }
        let mut role = vec![Role::Free; n];
        let mut fixed = vec![0.0; n];
        let mut excluded = 0;
        for (r, &c) in role.iter_mut().zip(&self.comp) {
            if !(has_in[c] && has_out[c]) {
                *r = Role::Excluded;
                excluded += 1;
            }
        }
        for (reg, sign) in [(inlet, 1.0), (outlet, -1.0)] {
            for &l in &self.region_pores[reg] {
                if role[l] != Role::Excluded {
                    role[l] = Role::Fixed;
                    fixed[l] = sign;
                }
            }
        }
        (role, fixed, excluded)
    }

    /// Matrix values and right-hand side for unit potential ±1 on the reservoirs.
    fn assemble(&self, role: &[Role], fixed: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.global.len();
        let mut val = vec![0.0; self.pattern.row_idx().len()];
        let mut rhs = vec![0.0; n];
        for (t, &(a, b, g, _)) in self.throats.iter().enumerate() {
            match (role[a], role[b]) {
                (Role::Free, Role::Free) => {
                    val[self.throat_slot[t]] -= g;
                    val[self.diag_slot[a]] += g;
                    val[self.diag_slot[b]] += g;
                }
                (Role::Free, Role::Fixed) => {
                    val[self.diag_slot[a]] += g;
                    rhs[a] += g * fixed[b];
                }
                (Role::Fixed, Role::Free) => {
                    val[self.diag_slot[b]] += g;
                    rhs[b] += g * fixed[a];
                }
                _ => {}
            }
        }
        // Identity rows scaled like the free rows, so that neither the factorisation nor the
        // residual norm of an iterative solve is dominated by the fixed values.
        let (mut sum, mut cnt) = (0.0, 0usize);
        for i in 0..n {
            if role[i] == Role::Free {
                sum += val[self.diag_slot[i]];
                cnt += 1;
            }
        }
        let scale = if cnt > 0 && sum > 0.0 {
            sum / cnt as f64
        } else {
            1.0
        };
        for i in 0..n {
            if role[i] != Role::Free {
                val[self.diag_slot[i]] = scale;
                rhs[i] = scale * fixed[i];
            }
        }
        (val, rhs)
    }

    fn solve_cholesky(
        &self,
        symbolic: &SymbolicCholesky<usize>,
        val: &[f64],
        rhs: &mut [f64],
    ) -> Result<(), PnmError> {
        let a = SparseColMatRef::new(self.pattern.as_ref(), val);
        let mut l_values = vec![0.0; symbolic.len_val()];
        let mut mem = MemBuffer::new(StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]));
        let stack = MemStack::new(&mut mem);
        let llt = symbolic
            .factorize_numeric_llt(
                &mut l_values,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|e| PnmError::Solver {
                message: format!("{e:?}"),
            })?;
        let n = rhs.len();
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            stack,
        );
        Ok(())
    }

    fn solve_pcg(
        &self,
        val: &[f64],
        rhs: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> Result<(), PnmError> {
        let n = rhs.len();
        let diag: Vec<f64> = (0..n).map(|i| val[self.diag_slot[i]]).collect();
        let off: Vec<(usize, usize, f64)> = self
            .throats
            .iter()
            .enumerate()
            .map(|(t, &(a, b, _, _))| (a, b, val[self.throat_slot[t]]))
            .filter(|x| x.2 != 0.0)
            .collect();
        let matvec = |x: &[f64], y: &mut [f64]| {
            for i in 0..n {
                y[i] = diag[i] * x[i];
            }
            for &(a, b, v) in &off {
                y[a] += v * x[b];
                y[b] += v * x[a];
            }
        };
        let b = rhs.to_vec();
        let bnorm = b
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let mut x: Vec<f64> = (0..n).map(|i| b[i] / diag[i]).collect();
        let mut r = vec![0.0; n];
        matvec(&x, &mut r);
        for i in 0..n {
            r[i] = b[i] - r[i];
        }
        let mut z: Vec<f64> = (0..n).map(|i| r[i] / diag[i]).collect();
        let mut p = z.clone();
        let mut rz: f64 = (0..n).map(|i| r[i] * z[i]).sum();
        let mut ap = vec![0.0; n];
        let mut res = f64::INFINITY;
        for _ in 0..max_iter {
            res = r.iter().map(|v| v * v).sum::<f64>().sqrt() / bnorm;
            if res <= tol {
                rhs.copy_from_slice(&x);
                return Ok(());
            }
            matvec(&p, &mut ap);
            let alpha = rz / (0..n).map(|i| p[i] * ap[i]).sum::<f64>();
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
                z[i] = r[i] / diag[i];
            }
            let rz_new: f64 = (0..n).map(|i| r[i] * z[i]).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        Err(PnmError::Solver {
            message: format!(
                "conjugate gradients stopped at {max_iter} iterations with relative residual {res:e} > {tol:e}"
            ),
        })
    }

    /// Geometric nested dissection of the pores (George 1973): bisect at the median of the
    /// longest extent, order the two halves recursively and the separator (the pores of one
    /// half with a neighbour in the other) last. Returns (new → old, old → new).
    fn nested_dissection(&self) -> (Vec<usize>, Vec<usize>) {
        let n = self.global.len();
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(a, b, _, _) in &self.throats {
            adj[a].push(b);
            adj[b].push(a);
        }
        let pos: Vec<[f64; 3]> = self.global.iter().map(|&g| self.net.pore_pos[g]).collect();
        let mut mark = vec![0usize; n];
        let mut stamp = 0usize;
        let mut order = Vec::with_capacity(n);
        let mut stack: Vec<(Vec<usize>, bool)> = vec![((0..n).collect(), false)];
        // Explicit stack: (set, emit) with `emit` = append the set as it is (a separator).
        while let Some((mut ids, emit)) = stack.pop() {
            if emit || ids.len() <= 32 {
                order.extend_from_slice(&ids);
                continue;
            }
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for &i in &ids {
                for k in 0..3 {
                    lo[k] = lo[k].min(pos[i][k]);
                    hi[k] = hi[k].max(pos[i][k]);
                }
            }
            let axis = (0..3)
                .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
                .unwrap_or(0);
            let mid = ids.len() / 2;
            ids.select_nth_unstable_by(mid, |&a, &b| {
                pos[a][axis].total_cmp(&pos[b][axis]).then(a.cmp(&b))
            });
            let right = ids.split_off(mid);
            stamp += 1;
            for &i in &right {
                mark[i] = stamp;
            }
            let (sep, left): (Vec<usize>, Vec<usize>) = ids
                .into_iter()
                .partition(|&i| adj[i].iter().any(|&j| mark[j] == stamp));
            // Popped in reverse: left, then right, then the separator.
            stack.push((sep, true));
            stack.push((right, false));
            stack.push((left, false));
        }
        let mut inv = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            inv[old] = new;
        }
        (order, inv)
    }

    /// Unit-potential solution (±1 on the reservoirs) for inlet region `inlet`.
    fn potential(
        &self,
        inlet: usize,
        outlet: usize,
        symbolic: Option<&SymbolicCholesky<usize>>,
        solver: SolverKind,
    ) -> Result<(Vec<Role>, Vec<f64>, usize), PnmError> {
        let (role, fixed, excluded) = self.roles(inlet, outlet);
        if !role.contains(&Role::Fixed) {
            return Err(PnmError::NoFlowPath { region: inlet });
        }
        let (val, mut rhs) = self.assemble(&role, &fixed);
        match (solver, symbolic) {
            (SolverKind::Cholesky, Some(s)) => self.solve_cholesky(s, &val, &mut rhs)?,
            (SolverKind::SharedPcg { .. }, Some(s)) => self.solve_cholesky(s, &val, &mut rhs)?,
            (SolverKind::JacobiPcg { tol, max_iter }, _) => {
                self.solve_pcg(&val, &mut rhs, tol, max_iter)?
            }
            (SolverKind::Cholesky | SolverKind::SharedPcg { .. }, _) => {
                let s = self.symbolic()?;
                self.solve_cholesky(&s, &val, &mut rhs)?
            }
        }
        Ok((role, rhs, excluded))
    }

    /// All directions by conjugate gradients preconditioned with one Cholesky factor of the
    /// whole control-sphere Laplacian `L + ε diag(L)` (ε grounds the constant mode: 1e-5 for
    /// the single-precision factor, 1e-9 in double). The iterations, residuals and matrix
    /// products are in double precision whatever the factor's, so the tolerance means the
    /// same; the single-precision factor costs a few more iterations (57 against 53 on the
    /// seed pack) and 15–25 % less time.
    ///
    /// Every direction's matrix is the principal submatrix `L_UU` of `L` on its free pores
    /// (a free pore's diagonal counts its throats to fixed pores too), and the preconditioner
    /// is `(B⁻¹)_UU`, the factor's solve with the fixed and excluded rows zeroed. That differs
    /// from `L_UU⁻¹` by a term of rank at most the number of fixed pores, so conjugate
    /// gradients converge in a few tens of iterations where Jacobi needs thousands; the
    /// directions advance together so each iteration is one multi-right-hand-side solve.
    fn shared_pcg(
        &self,
        regs: &[&Region],
        symbolic: &SymbolicCholesky<usize>,
        tol: f64,
        max_iter: usize,
    ) -> Result<(Vec<Solved>, usize), PnmError> {
        let n = self.global.len();
        let m = regs.len();
        // The Laplacian with all pores free.
        let mut val = vec![0.0; self.pattern.row_idx().len()];
        let mut deg = vec![0.0; n];
        for (t, &(a, b, g, _)) in self.throats.iter().enumerate() {
            val[self.throat_slot[t]] -= g;
            deg[a] += g;
            deg[b] += g;
        }
        let mean_deg = deg.iter().sum::<f64>() / n.max(1) as f64;
        // Grounds the constant mode; in the factor's single precision it must stay above
        // the rounding.
        let ground = 1e-5;
        for i in 0..n {
            val[self.diag_slot[i]] = if deg[i] > 0.0 {
                deg[i] * (1.0 + ground)
            } else {
                // An isolated pore: any positive pivot (1 when every throat is closed, which
                // the direction loop then reports as no flow path).
                if mean_deg > 0.0 { mean_deg } else { 1.0 }
            };
        }
        // The shared factor is only a preconditioner: conjugate gradients in f64 reach the
        // same tolerance whatever its precision, and single precision halves the memory
        // traffic of the triangular solves that dominate the iterations (BENCHMARKS.md §15).
        let val32: Vec<f32> = val.iter().map(|&v| v as f32).collect();
        let a = SparseColMatRef::new(self.pattern.as_ref(), &val32);
        let mut l_values = vec![0.0f32; symbolic.len_val()];
        let mut mem = MemBuffer::new(StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f32>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f32>(m.max(1), Par::Seq),
        ]));
        let llt = symbolic
            .factorize_numeric_llt(
                &mut l_values,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| PnmError::Solver {
                message: format!("{e:?}"),
            })?;
        let mut z32 = vec![0.0f32; n * m];
        self.pcg_columns(regs, &deg, tol, max_iter, &mut |z: &mut [f64], k: usize| {
            for (a, &b) in z32.iter_mut().zip(z.iter()) {
                *a = b as f32;
            }
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut z32[..n * k], n, k),
                Par::Seq,
                MemStack::new(&mut mem),
            );
            for (a, &b) in z.iter_mut().zip(z32.iter()) {
                *a = b as f64;
            }
        })
    }

    /// The conjugate-gradient iterations of [`Problem::shared_pcg`], all directions together;
    /// `precond(z, k)` applies the shared factor's solve to the first `k` columns of `z`
    /// (`n × k`, column-major) in place.
    fn pcg_columns(
        &self,
        regs: &[&Region],
        deg: &[f64],
        tol: f64,
        max_iter: usize,
        precond: &mut dyn FnMut(&mut [f64], usize),
    ) -> Result<(Vec<Solved>, usize), PnmError> {
        let n = self.global.len();
        let m = regs.len();
        let off: Vec<(usize, usize, f64)> =
            self.throats.iter().map(|&(a, b, g, _)| (a, b, g)).collect();
        // L p for p zero off the free set, kept on the free set.
        let matvec = |free: &[bool], p: &[f64], y: &mut [f64]| {
            for i in 0..n {
                y[i] = deg[i] * p[i];
            }
            for &(a, b, g) in &off {
                y[a] -= g * p[b];
                y[b] -= g * p[a];
            }
            for i in 0..n {
                if !free[i] {
                    y[i] = 0.0;
                }
            }
        };
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
        struct Col {
            role: Vec<Role>,
            fixed: Vec<f64>,
            excluded: usize,
            free: Vec<bool>,
            x: Vec<f64>,
            r: Vec<f64>,
            p: Vec<f64>,
            rz: f64,
            bnorm: f64,
            done: bool,
            res: f64,
        }
        let mut cols: Vec<Col> = Vec::with_capacity(m);
        for reg in regs {
            let (role, fixed, excluded) = self.roles(reg.index, reg.opposite);
            if !role.contains(&Role::Fixed) {
                return Err(PnmError::NoFlowPath { region: reg.index });
            }
            let free: Vec<bool> = role.iter().map(|&r| r == Role::Free).collect();
            let mut b = vec![0.0; n];
            for &(a, bb, g, _) in &self.throats {
                match (role[a], role[bb]) {
                    (Role::Free, Role::Fixed) => b[a] += g * fixed[bb],
                    (Role::Fixed, Role::Free) => b[bb] += g * fixed[a],
                    _ => {}
                }
            }
            let bnorm = dot(&b, &b).sqrt();
            cols.push(Col {
                role,
                fixed,
                excluded,
                free,
                x: vec![0.0; n],
                r: b,
                p: vec![0.0; n],
                rz: 0.0,
                bnorm,
                done: bnorm == 0.0,
                res: 0.0,
            });
        }
        let mut z = vec![0.0; n * m];
        let mut ap = vec![0.0; n];
        let mut iter = 0usize;
        loop {
            let active: Vec<usize> = (0..m).filter(|&c| !cols[c].done).collect();
            if active.is_empty() {
                break;
            }
            if iter >= max_iter {
                let worst = active.iter().map(|&c| cols[c].res).fold(0.0, f64::max);
                return Err(PnmError::Solver {
                    message: format!(
                        "shared-factor conjugate gradients stopped at {max_iter} iterations with relative residual {worst:e} > {tol:e} in {} of {m} directions",
                        active.len()
                    ),
                });
            }
            // z = (B⁻¹)_UU r for every active direction in one solve.
            let k = active.len();
            for (j, &c) in active.iter().enumerate() {
                z[j * n..(j + 1) * n].copy_from_slice(&cols[c].r);
            }
            precond(&mut z[..n * k], k);
            for (j, &c) in active.iter().enumerate() {
                let col = &mut cols[c];
                let zc = &mut z[j * n..(j + 1) * n];
                for (zi, &free) in zc.iter_mut().zip(&col.free) {
                    if !free {
                        *zi = 0.0;
                    }
                }
                let rz_new = dot(&col.r, zc);
                let beta = if iter == 0 { 0.0 } else { rz_new / col.rz };
                col.rz = rz_new;
                for (pi, &zi) in col.p.iter_mut().zip(zc.iter()) {
                    *pi = zi + beta * *pi;
                }
                matvec(&col.free, &col.p, &mut ap);
                let pap = dot(&col.p, &ap);
                // Not `pap <= 0.0`: a NaN must stop the column too.
                if pap.is_nan() || pap <= 0.0 {
                    // Exact solution reached (or breakdown): nothing left to reduce.
                    col.done = true;
                    continue;
                }
                let alpha = col.rz / pap;
                for ((xi, ri), (&pi, &api)) in col
                    .x
                    .iter_mut()
                    .zip(col.r.iter_mut())
                    .zip(col.p.iter().zip(&ap))
                {
                    *xi += alpha * pi;
                    *ri -= alpha * api;
                }
                col.res = dot(&col.r, &col.r).sqrt() / col.bnorm;
                if col.res <= tol {
                    col.done = true;
                }
            }
            iter += 1;
        }
        let sols = cols
            .into_iter()
            .map(|c| {
                let mut u = c.x;
                for ((ui, role), &fixed) in u.iter_mut().zip(&c.role).zip(&c.fixed) {
                    if *role != Role::Free {
                        *ui = fixed;
                    }
                }
                (c.role, u, c.excluded)
            })
            .collect();
        Ok((sols, iter))
    }

    fn symbolic(&self) -> Result<SymbolicCholesky<usize>, PnmError> {
        let (fwd, inv) = self.nested_dissection();
        let ordering =
            SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(&fwd, &inv, fwd.len()));
        factorize_symbolic_cholesky(
            self.pattern.as_ref(),
            Side::Lower,
            ordering,
            Default::default(),
        )
        .map_err(|e| PnmError::Solver {
            message: format!("{e:?}"),
        })
    }

    fn summarise(
        &self,
        reg: &Region,
        role: &[Role],
        u: &[f64],
        excluded: usize,
        opts: &SolveOptions,
    ) -> DirectionResult {
        let net = self.net;
        let to_si = net.conductance_to_si;
        let l = 2.0 * self.cv.radius;
        let p = 0.5 * opts.pressure_gradient_pa_per_m * l;
        let outlet = reg.opposite;
        let is_in = |i: usize| role[i] == Role::Fixed && u[i] > 0.0;
        let is_out = |i: usize| role[i] == Role::Fixed && u[i] < 0.0;
        let (mut q_in, mut q_out) = (0.0, 0.0);
        let mut flux = [0.0; 3];
        for &(a, b, g, _) in &self.throats {
            if role[a] == Role::Excluded || role[b] == Role::Excluded {
                continue;
            }
            let q = g * to_si * p * (u[a] - u[b]);
            if is_in(a) && !is_in(b) {
                q_in += q;
            } else if is_in(b) && !is_in(a) {
                q_in -= q;
            }
            if is_out(b) && !is_out(a) {
                q_out += q;
            } else if is_out(a) && !is_out(b) {
                q_out -= q;
            }
            let (xa, xb) = (net.pore_pos[self.global[a]], net.pore_pos[self.global[b]]);
            for k in 0..3 {
                flux[k] += q * (xb[k] - xa[k]);
            }
        }
        let vol = 4.0 / 3.0 * std::f64::consts::PI * self.cv.radius.powi(3);
        for f in &mut flux {
            *f /= vol;
        }
        // Least-squares plane p ≈ p0 + g·(x − x̄) over the active shell pores.
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Vector3::<f64>::zeros();
        let mut pts = Vec::new();
        for v in &self.region_pores {
            for &l in v {
                if role[l] != Role::Excluded {
                    pts.push((net.pore_pos[self.global[l]], p * u[l]));
                }
            }
        }
        let cnt = pts.len().max(1) as f64;
        let mut xm = [0.0; 3];
        let mut pm = 0.0;
        for (x, pv) in &pts {
            for k in 0..3 {
                xm[k] += x[k] / cnt;
            }
            pm += pv / cnt;
        }
        for (x, pv) in &pts {
            let d = nalgebra::Vector3::new(x[0] - xm[0], x[1] - xm[1], x[2] - xm[2]);
            m += d * d.transpose();
            rhs += d * (pv - pm);
        }
        let grad = m
            .try_inverse()
            .map(|mi| mi * rhs)
            .unwrap_or_else(nalgebra::Vector3::zeros);
        let inlet_n = self.region_pores[reg.index]
            .iter()
            .filter(|&&i| role[i] == Role::Fixed)
            .count();
        let outlet_n = self.region_pores[outlet]
            .iter()
            .filter(|&&i| role[i] == Role::Fixed)
            .count();
        let c_eff = (q_in.abs() + q_out.abs()) / (2.0 * 2.0 * p);
        let area = reg.solid_angle_sr * self.cv.radius * self.cv.radius;
        DirectionResult {
            region: *reg,
            outlet_region: outlet,
            equal_area: equal_area_lower(reg.direction),
            inlet_pores: inlet_n,
            outlet_pores: outlet_n,
            excluded_pores: excluded,
            inflow_m3_per_s: q_in,
            outflow_m3_per_s: q_out,
            imbalance: (q_in - q_out).abs() / q_in.abs().max(q_out.abs()).max(f64::MIN_POSITIVE),
            conductance_m3_per_pa_s: c_eff,
            length_m: l,
            area_m2: area,
            k_m2: c_eff * opts.viscosity_pa_s * l / area,
            mean_flux_m_per_s: flux,
            mean_neg_grad_pa_per_m: [-grad[0], -grad[1], -grad[2]],
            solved: true,
        }
    }
}

fn check_opts(opts: &SolveOptions) -> Result<(), PnmError> {
    for (field, v) in [
        ("viscosity_pa_s", opts.viscosity_pa_s),
        (
            "pressure_gradient_pa_per_m",
            opts.pressure_gradient_pa_per_m,
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PnmError::InvalidOption {
                field,
                value: v,
                allowed: "finite and > 0",
            });
        }
    }
    if let SolverKind::JacobiPcg { tol, .. } | SolverKind::SharedPcg { tol, .. } = opts.solver
        && !(tol.is_finite() && tol > 0.0 && tol < 1.0)
    {
        return Err(PnmError::InvalidOption {
            field: "solver.tol",
            value: tol,
            allowed: "0 < tol < 1",
        });
    }
    Ok(())
}

/// The 58 directional permeabilities of `net` in the control sphere `cv`.
pub fn directional_permeability(
    net: &Network,
    cv: &ControlVolume,
    opts: &SolveOptions,
) -> Result<DirectionalResults, PnmError> {
    check_opts(opts)?;
    cv.check()?;
    let prob = Problem::new(net, cv)?;
    let t0 = std::time::Instant::now();
    let symbolic = match opts.solver {
        SolverKind::Cholesky | SolverKind::SharedPcg { .. } => Some(prob.symbolic()?),
        SolverKind::JacobiPcg { .. } => None,
    };
    let symbolic_s = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let regs = regions();
    let unique: Vec<&Region> = regs.iter().filter(|r| r.index < r.opposite).collect();
    let mut iterations = 0;
    let solved: Vec<DirectionResult> = match (opts.solver, symbolic.as_ref()) {
        (SolverKind::SharedPcg { tol, max_iter }, Some(sym)) => {
            let (sols, it) = prob.shared_pcg(&unique, sym, tol, max_iter)?;
            iterations = it;
            unique
                .iter()
                .zip(sols)
                .map(|(reg, (role, u, excluded))| prob.summarise(reg, &role, &u, excluded, opts))
                .collect()
        }
        _ => unique
            .par_iter()
            .map(|reg| {
                let (role, u, excluded) =
                    prob.potential(reg.index, reg.opposite, symbolic.as_ref(), opts.solver)?;
                Ok(prob.summarise(reg, &role, &u, excluded, opts))
            })
            .collect::<Result<_, PnmError>>()?,
    };
    let solves_s = t1.elapsed().as_secs_f64();
    let mut directions: Vec<Option<DirectionResult>> = vec![None; N_REGIONS];
    for d in solved {
        let o = d.region.opposite;
        let mut m = d.clone();
        m.region = regs[o];
        m.outlet_region = d.region.index;
        m.equal_area = equal_area_lower(regs[o].direction);
        std::mem::swap(&mut m.inlet_pores, &mut m.outlet_pores);
        std::mem::swap(&mut m.inflow_m3_per_s, &mut m.outflow_m3_per_s);
        m.mean_flux_m_per_s = d.mean_flux_m_per_s.map(|v| -v);
        m.mean_neg_grad_pa_per_m = d.mean_neg_grad_pa_per_m.map(|v| -v);
        // Same flows and the same inlet area (the thesis's `Area(lat)` of the solved
        // region), so the pair carries one value.
        m.solved = false;
        let i = d.region.index;
        directions[i] = Some(d);
        directions[o] = Some(m);
    }
    let directions: Vec<DirectionResult> = directions.into_iter().flatten().collect();
    let max_imbalance = directions.iter().map(|d| d.imbalance).fold(0.0, f64::max);
    Ok(DirectionalResults {
        pores_in_cv: prob.global.len(),
        open_throats: prob.throats.len(),
        shell_pores: prob.region_pores.iter().map(Vec::len).sum(),
        isolated_pores: prob.isolated,
        max_imbalance,
        symbolic_s,
        solves_s,
        iterations,
        directions,
    })
}

/// Pressures and throat flows of the solve with inlet region `inlet` (for VTK output).
pub fn flow_field(
    net: &Network,
    cv: &ControlVolume,
    opts: &SolveOptions,
    inlet: usize,
) -> Result<FlowField, PnmError> {
    check_opts(opts)?;
    cv.check()?;
    if inlet >= N_REGIONS {
        return Err(PnmError::InvalidOption {
            field: "inlet region",
            value: inlet as f64,
            allowed: "0..=57",
        });
    }
    let prob = Problem::new(net, cv)?;
    let outlet = crate::regions::opposite(inlet);
    let (role, u, _) = prob.potential(inlet, outlet, None, opts.solver)?;
    let p = 0.5 * opts.pressure_gradient_pa_per_m * 2.0 * cv.radius;
    let mut pressure = vec![f64::NAN; net.pore_pos.len()];
    for (l, &gi) in prob.global.iter().enumerate() {
        if role[l] != Role::Excluded {
            pressure[gi] = p * u[l];
        }
    }
    let mut flow = vec![0.0; net.throats.len()];
    for &(_, _, g, k) in &prob.throats {
        let (a, b) = net.throats[k];
        let (pa, pb) = (pressure[a as usize], pressure[b as usize]);
        if pa.is_finite() && pb.is_finite() {
            flow[k] = g * net.conductance_to_si * (pa - pb);
        }
    }
    Ok(FlowField {
        inlet_region: inlet,
        pressure_pa: pressure,
        flow_m3_per_s: flow,
    })
}
