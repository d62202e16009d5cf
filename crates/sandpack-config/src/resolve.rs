//! An experiment file checked and converted into the laboratory's SI structs
//! ([`Experiment`]): every value through the range table ([`crate::keys`]), every missing
//! value from the default its SI struct holds, and the checks that need several values at
//! once (the procedure and its boundary, the porosity a distribution can reach, the grain
//! count, the stiffness against the target stress).

use crate::keys::{self, MAX_OVERLAP_AT_TARGET, MAX_PARTICLES, allowed_units, check, ranged};
use crate::schema::*;
use crate::{ExperimentError, invalid};
use sandpack_dem::law::{PairLaw, pair_const};
use sandpack_dem::{ContactLaw, Elasticity, ViscousDamping};
use sandpack_lab::experiment::{
    BondSpec, Elastic, Experiment, Geometry, ImportSpec, MaterialSpec, PermeabilitySpec,
    RollingSpec, SpecimenSpec,
};
use sandpack_lab::gsd;
use sandpack_lab::membrane::{MembraneCorrection, MembraneParams};
use sandpack_lab::procedure::{
    ConsolidationParams, Lateral, Loading, OutputParams, ProcedureConfig, ProcedureKind, Ramp,
    ShearParams, StressTarget,
};
use sandpack_lab::servo::ServoParams;
use sandpack_lab::specimen::FloaterParams;
use sandpack_units::{Dimension as Dim, parse_quantity};

/// A geometry's named extents (key, value in m), for messages that name what was typed.
type Extents = Vec<(&'static str, f64)>;

impl ExperimentFile {
    /// Check every value and convert to SI.
    pub fn resolve(&self) -> Result<Experiment, ExperimentError> {
        let specimen = self.resolve_specimen()?;
        let material = self.resolve_material()?;
        let bonds = match &self.bonds {
            None => None,
            Some(b) => Some(BondSpec {
                kn: keys::PB_KN.get(&b.pb_kn)?,
                ks: keys::PB_KS.get(&b.pb_ks)?,
                radius_multiplier: keys::RADIUS_MULTIPLIER.get_or(
                    b.radius_multiplier.as_ref(),
                    BondSpec::DEFAULT_RADIUS_MULTIPLIER,
                )?,
                tensile_strength: keys::TENSILE_STRENGTH.get(&b.tensile_strength)?,
                shear_strength: keys::SHEAR_STRENGTH.get(&b.shear_strength)?,
                install: b.install,
            }),
        };
        let rolling = self.resolve_rolling()?;
        let geometry = specimen.geometry;
        let kind = self.procedure;
        let lateral = self.lateral.unwrap_or(match kind {
            ProcedureKind::Oedometer => Lateral::RigidWall,
            _ => Lateral::Membrane,
        });
        let allowed_lateral = match (kind, geometry) {
            (ProcedureKind::Oedometer, Geometry::Cylinder { .. }) => lateral == Lateral::RigidWall,
            (ProcedureKind::Triaxial, Geometry::Cylinder { .. }) => lateral == Lateral::Membrane,
            (ProcedureKind::TrueTriaxial, Geometry::Cuboid { .. }) => {
                matches!(lateral, Lateral::Membrane | Lateral::ServoWalls)
            }
            _ => false,
        };
        if !allowed_lateral {
            return Err(invalid(
                "procedure/lateral/specimen.geometry",
                format!(
                    "{kind:?} with {lateral:?} on a {}",
                    if matches!(geometry, Geometry::Cylinder { .. }) {
                        "cylinder"
                    } else {
                        "cuboid"
                    }
                ),
                "not a valid combination",
                "oedometer: cylinder + rigid-wall; triaxial: cylinder + membrane; true-triaxial: cuboid + membrane or servo-walls",
            ));
        }
        let consolidation = self.resolve_consolidation(geometry)?;
        // An imported pack's grains are known only when it is read: `check_stiffness_for`.
        if specimen.import.is_none() {
            let d = specimen.bins.iter().map(|b| b.0).fold(0.0, f64::max);
            check_stiffness(&material, d, &consolidation.target)?;
        }
        let shear = self.resolve_shear()?;
        let output = self.resolve_output(shear.axial_strain)?;
        let membrane = self.resolve_membrane(geometry)?;
        let on = PermeabilitySection {
            enabled: true,
            control_radius: None,
            conductance: None,
            viscosity: None,
            k0: None,
            spheres: None,
            bootstrap: None,
            offset_tolerance: None,
            seed: None,
            solver: None,
            tessellation: None,
        };
        let d = PermeabilitySpec::default();
        let permeability = match self.permeability.as_ref().unwrap_or(&on) {
            p if p.enabled => Some(PermeabilitySpec {
                control_radius: keys::CONTROL_RADIUS
                    .get_or(p.control_radius.as_ref(), d.control_radius)?,
                conductance: p.conductance.unwrap_or(d.conductance),
                viscosity: keys::VISCOSITY.get_or(p.viscosity.as_ref(), d.viscosity)?,
                k0: p.k0.unwrap_or(d.k0),
                spheres: p.spheres.unwrap_or(d.spheres),
                bootstrap: keys::BOOTSTRAP
                    .get_or(None, p.bootstrap.map_or(d.bootstrap as f64, |n| n as f64))?
                    as usize,
                offset_tolerance: keys::OFFSET_TOLERANCE
                    .get_or(p.offset_tolerance.as_ref(), d.offset_tolerance)?,
                seed: p.seed.unwrap_or(d.seed),
                solver: p.solver.unwrap_or(d.solver),
                tessellation: p.tessellation.unwrap_or(d.tessellation),
            }),
            _ => None,
        };
        Ok(Experiment {
            name: self
                .name
                .clone()
                .unwrap_or_else(|| Experiment::DEFAULT_NAME.into()),
            specimen,
            material,
            bonds,
            rolling,
            procedure: ProcedureConfig {
                kind,
                lateral,
                consolidation,
                shear,
                output,
                membrane,
            },
            permeability,
        })
    }

    fn resolve_geometry(&self) -> Result<(Geometry, Extents), ExperimentError> {
        let g = &self.specimen.geometry;
        let shape = match g.shape {
            Shape::Cylinder => "cylinder",
            Shape::Cuboid => "cuboid",
        };
        let (needed, unused): (&[&str], &[&str]) = match g.shape {
            Shape::Cylinder => (&["diameter", "height"], &["width_x", "width_y"]),
            Shape::Cuboid => (&["width_x", "width_y", "height"], &["diameter"]),
        };
        let field = |name: &str| match name {
            "diameter" => g.diameter.as_ref(),
            "width_x" => g.width_x.as_ref(),
            "width_y" => g.width_y.as_ref(),
            _ => g.height.as_ref(),
        };
        for u in unused {
            if let Some(v) = field(u) {
                return Err(invalid(
                    &format!("specimen.geometry.{u}"),
                    v,
                    &format!("a {shape} has no {u}"),
                    format!("shape = \"{shape}\" takes {}", needed.join(", ")),
                ));
            }
        }
        let mut extents = Vec::new();
        for n in needed {
            let key = format!("specimen.geometry.{n}");
            let v = field(n).ok_or_else(|| {
                invalid(
                    &key,
                    "missing",
                    &format!("a {shape} needs it"),
                    format!("shape = \"{shape}\" takes {}", needed.join(", ")),
                )
            })?;
            let name: &'static str = match *n {
                "diameter" => "specimen.geometry.diameter",
                "width_x" => "specimen.geometry.width_x",
                "width_y" => "specimen.geometry.width_y",
                _ => "specimen.geometry.height",
            };
            extents.push((name, keys::LENGTH.get_as(&key, v)?));
        }
        let x = |k: usize| extents[k].1;
        let geometry = match g.shape {
            Shape::Cylinder => Geometry::Cylinder {
                diameter: x(0),
                height: x(1),
            },
            Shape::Cuboid => Geometry::Cuboid {
                width_x: x(0),
                width_y: x(1),
                height: x(2),
            },
        };
        Ok((geometry, extents))
    }

    fn resolve_specimen(&self) -> Result<SpecimenSpec, ExperimentError> {
        let s = &self.specimen;
        let (geometry, extents) = self.resolve_geometry()?;
        if let Some(imp) = self.resolve_import()? {
            return Ok(SpecimenSpec {
                geometry,
                porosity: f64::NAN,
                seed: s.seed,
                bins: Vec::new(),
                floaters: self.resolve_floaters()?,
                import: Some(imp),
                rounding: Default::default(),
            });
        }
        let Some(porosity_value) = &s.porosity else {
            return Err(invalid(
                "specimen.porosity",
                "missing",
                "required when the specimen is generated",
                "a porosity in (0.2, 0.7], or `pack = \"file\"` to start from a pack",
            ));
        };
        let porosity = keys::POROSITY.get(porosity_value)?;
        let scale = keys::SIZE_SCALE.get_or(s.size_scale.as_ref(), 1.0)?;
        let mut bins: Vec<(f64, f64)> = match (&s.distribution, &s.bins) {
            (Some(NamedDistribution::MediumOttawa), None) => gsd::MEDIUM_OTTAWA.to_vec(),
            (None, Some(b)) if !b.is_empty() => {
                let mut out: Vec<(f64, f64)> = Vec::with_capacity(b.len());
                for (k, bin) in b.iter().enumerate() {
                    let key = format!("specimen.bins[{k}].diameter");
                    let d = keys::BIN_DIAMETER.get_as(&key, &bin.diameter)?;
                    let f = keys::MASS_FRACTION.get_as(
                        &format!("specimen.bins[{k}].mass_fraction"),
                        &bin.mass_fraction,
                    )?;
                    if let Some(&(prev, _)) = out.last()
                        && d <= prev
                    {
                        return Err(invalid(
                            &key,
                            &bin.diameter,
                            &format!(
                                "bins must ascend in diameter, each larger than the one before ({prev:e} m)"
                            ),
                            "bins sorted from the finest to the coarsest, no diameter twice",
                        ));
                    }
                    out.push((d, f));
                }
                out
            }
            _ => {
                return Err(invalid(
                    "specimen.distribution/specimen.bins",
                    "both or neither",
                    "give exactly one",
                    "distribution = \"medium-ottawa\", or bins = [{ diameter = \"420 um\", mass_fraction = 0.36 }, ...]",
                ));
            }
        };
        let total: f64 = bins.iter().map(|b| b.1).sum();
        if (total - 1.0).abs() > 0.01 {
            return Err(invalid(
                "specimen.bins.mass_fraction",
                total,
                "fractions must add up to 1",
                "a sum within 1 ± 0.01",
            ));
        }
        for b in &mut bins {
            b.0 *= scale;
            b.1 /= total;
        }
        let rcp = gsd::random_close_porosity(&bins);
        if porosity < rcp - gsd::RCP_MARGIN {
            return Err(invalid(
                "specimen.porosity",
                porosity_value,
                &format!(
                    "denser than random close packing of this distribution (porosity about \
                     {rcp:.3}): radius expansion cannot reach it without large overlaps"
                ),
                format!("[{:.3}, {}]", rcp - gsd::RCP_MARGIN, gsd::RLP_POROSITY),
            ));
        }
        if porosity > gsd::RLP_POROSITY {
            return Err(invalid(
                "specimen.porosity",
                porosity_value,
                "too loose to carry load: looser than random loose packing, so a frictionless \
                 radius-expansion pack keeps grains that touch nothing (this sand packs at \
                 about 0.35–0.45)",
                format!("[{:.3}, {}]", rcp - gsd::RCP_MARGIN, gsd::RLP_POROSITY),
            ));
        }
        let d_max = bins.iter().map(|b| b.0).fold(0.0, f64::max);
        for (key, value) in &extents {
            if *value < gsd::MIN_EXTENT_IN_DIAMETERS * d_max {
                return Err(invalid(
                    key,
                    format!("{value:e} m"),
                    &format!(
                        "narrower than {} of the largest grains ({d_max:e} m)",
                        gsd::MIN_EXTENT_IN_DIAMETERS
                    ),
                    format!(
                        "at least {:e} m, or smaller grains",
                        gsd::MIN_EXTENT_IN_DIAMETERS * d_max
                    ),
                ));
            }
        }
        let solid = geometry.volume() * (1.0 - porosity);
        let estimate: f64 = bins
            .iter()
            .map(|&(d, f)| f * solid / (std::f64::consts::PI / 6.0 * d * d * d))
            .sum();
        if !(estimate <= MAX_PARTICLES) {
            return Err(invalid(
                "specimen.geometry",
                format!("{geometry:?}"),
                &format!("the specimen would hold about {estimate:.2e} grains"),
                format!(
                    "at most {MAX_PARTICLES:.0e} grains: a smaller specimen, or coarser grains (size_scale)"
                ),
            ));
        }
        // The packing's own checks (counts, reachable porosity), before anything is created.
        let g = gsd::Gsd::from_bins(&bins, 0.0).map_err(|e| {
            invalid(
                "specimen.bins",
                "the distribution",
                &e.to_string(),
                "see above",
            )
        })?;
        let rounding = s.rounding.unwrap_or_default();
        g.counts(porosity, geometry, rounding).map_err(|e| {
            invalid(
                "specimen",
                format!("porosity {porosity} in {geometry:?}"),
                &e.to_string(),
                "a larger specimen or a porosity the counts can reach",
            )
        })?;
        let floaters = self.resolve_floaters()?;
        Ok(SpecimenSpec {
            geometry,
            porosity,
            seed: s.seed,
            bins,
            floaters,
            import: None,
            rounding,
        })
    }

    fn resolve_floaters(&self) -> Result<Option<FloaterParams>, ExperimentError> {
        let s = &self.specimen;
        Ok(match &s.floaters {
            None => None,
            Some(f) => {
                let d = FloaterParams::default();
                let min_contacts = f.min_contacts.unwrap_or(d.min_contacts);
                if min_contacts > 26 {
                    return Err(invalid(
                        "specimen.floaters.min_contacts",
                        min_contacts,
                        "out of range",
                        "an integer in [0, 26]",
                    ));
                }
                Some(FloaterParams {
                    min_contacts,
                    count_walls: f.count_walls.unwrap_or(d.count_walls),
                    gap: keys::FLOATER_GAP.get_or(f.gap.as_ref(), d.gap)?,
                })
            }
        })
    }

    /// `[specimen] pack`, `pack_format`, `pack_unit`, `walls`; None when no pack is given.
    fn resolve_import(&self) -> Result<Option<ImportSpec>, ExperimentError> {
        let s = &self.specimen;
        let Some(pack) = &s.pack else {
            if s.walls.is_some() || s.pack_format.is_some() || s.pack_unit.is_some() {
                return Err(invalid(
                    "specimen.walls/pack_format/pack_unit",
                    "given without specimen.pack",
                    "these keys describe an imported pack",
                    "add pack = \"file\" or remove them",
                ));
            }
            return Ok(None);
        };
        if s.porosity.is_some()
            || s.distribution.is_some()
            || s.bins.is_some()
            || s.size_scale.is_some()
            || s.rounding.is_some()
        {
            return Err(invalid(
                "specimen.porosity/distribution/bins/size_scale/rounding",
                "given with specimen.pack",
                "they describe a generated specimen; an imported pack brings its own grains",
                "remove them, or remove pack to generate the specimen",
            ));
        }
        if pack.trim().is_empty() {
            return Err(invalid(
                "specimen.pack",
                "\"\"",
                "empty file name",
                "a pack file",
            ));
        }
        let unit = keys::PACK_UNIT.get_or(s.pack_unit.as_ref(), 1.0)?;
        Ok(Some(ImportSpec {
            pack: pack.clone(),
            format: s.pack_format.clone(),
            unit,
            walls: s.walls.clone(),
        }))
    }

    fn resolve_material(&self) -> Result<MaterialSpec, ExperimentError> {
        let m = &self.material;
        let law = match m.contact {
            ContactChoice::Linear => "linear",
            ContactChoice::HertzMindlin => "hertz-mindlin",
            ContactChoice::FullHertzMindlin => "full-hertz-mindlin",
        };
        let uses = match m.contact {
            ContactChoice::Linear => "kn, ks, wall_stiffness",
            ContactChoice::HertzMindlin => "shear_modulus, poisson, wall_overlap_factor",
            ContactChoice::FullHertzMindlin => "shear_modulus, poisson",
        };
        let need = |name: &str, v: &Option<Value>| -> Result<Value, ExperimentError> {
            v.clone().ok_or_else(|| {
                invalid(
                    &format!("material.{name}"),
                    "missing",
                    &format!("required by contact = \"{law}\""),
                    format!("contact = \"{law}\" takes {uses}"),
                )
            })
        };
        // A key of another law would be silently ignored: refuse it by name.
        let foreign: &[(&str, &Option<Value>)] = match m.contact {
            ContactChoice::Linear => &[
                ("shear_modulus", &m.shear_modulus),
                ("poisson", &m.poisson),
                ("wall_overlap_factor", &m.wall_overlap_factor),
            ],
            ContactChoice::HertzMindlin => &[
                ("kn", &m.kn),
                ("ks", &m.ks),
                ("wall_stiffness", &m.wall_stiffness),
            ],
            ContactChoice::FullHertzMindlin => &[
                ("kn", &m.kn),
                ("ks", &m.ks),
                ("wall_stiffness", &m.wall_stiffness),
                ("wall_overlap_factor", &m.wall_overlap_factor),
            ],
        };
        for (name, v) in foreign {
            if let Some(v) = v {
                return Err(invalid(
                    &format!("material.{name}"),
                    v,
                    &format!("not used by contact = \"{law}\""),
                    format!(
                        "contact = \"{law}\" takes {uses}; remove {name} or choose another contact law"
                    ),
                ));
            }
        }
        let elastic = match m.contact {
            ContactChoice::Linear => {
                let kn = keys::KN.get(&need("kn", &m.kn)?)?;
                let ks = keys::KS.get(&need("ks", &m.ks)?)?;
                let wall_kn = keys::WALL_STIFFNESS.get_or(m.wall_stiffness.as_ref(), kn)?;
                Elastic::Linear { kn, ks, wall_kn }
            }
            ContactChoice::HertzMindlin | ContactChoice::FullHertzMindlin => {
                let g = keys::SHEAR_MODULUS.get(&need("shear_modulus", &m.shear_modulus)?)?;
                let nu = keys::POISSON.get(&need("poisson", &m.poisson)?)?;
                let wof = keys::WALL_OVERLAP_FACTOR.get_or(
                    m.wall_overlap_factor.as_ref(),
                    Elastic::DEFAULT_WALL_OVERLAP_FACTOR,
                )?;
                if wof != 1.0 && wof != 2.0 {
                    return Err(invalid(
                        "material.wall_overlap_factor",
                        wof,
                        "not allowed",
                        "1 or 2",
                    ));
                }
                Elastic::Hertz {
                    shear_modulus: g,
                    poisson: nu,
                    full: m.contact == ContactChoice::FullHertzMindlin,
                    wall_overlap_factor: wof,
                }
            }
        };
        Ok(MaterialSpec {
            elastic,
            density: keys::DENSITY.get(&m.density)?,
            friction: keys::FRICTION.get(&m.friction)?,
            wall_friction: keys::WALL_FRICTION.get(&m.wall_friction)?,
            local_damping: keys::LOCAL_DAMPING.get_or(
                m.local_damping.as_ref(),
                MaterialSpec::default_local_damping(),
            )?,
            density_scaling: keys::DENSITY_SCALING.get_or(
                m.density_scaling.as_ref(),
                MaterialSpec::default_density_scaling(),
            )?,
            time_step_safety: keys::TIME_STEP_SAFETY.get_or(
                m.time_step_safety.as_ref(),
                elastic.default_time_step_safety(),
            )?,
        })
    }

    fn resolve_rolling(&self) -> Result<RollingSpec, ExperimentError> {
        let Some(r) = &self.rolling else {
            return Ok(RollingSpec::None);
        };
        match (r.crf, r.law) {
            (Some(crf), None) => {
                if r.mu_r.is_some()
                    || r.stiffness_factor.is_some()
                    || r.damping_ratio.is_some()
                    || r.twisting.is_some()
                {
                    return Err(invalid(
                        "rolling",
                        "crf with law parameters",
                        "mu_r/stiffness_factor/damping_ratio/twisting belong to law = \"elastic-plastic\"",
                        "rolling = { crf = 10 } or rolling = { law = \"elastic-plastic\", mu_r = 0.1 }",
                    ));
                }
                check("rolling.crf", crf as f64, crf, 1.0, true, 1e6, "steps")?;
                Ok(RollingSpec::Curb { crf })
            }
            (None, Some(RollingLaw::ElasticPlastic)) => {
                let mu_r = r.mu_r.as_ref().ok_or_else(|| {
                    invalid(
                        "rolling.mu_r",
                        "missing",
                        "required by law = \"elastic-plastic\"",
                        keys::MU_R.range(),
                    )
                })?;
                let RollingSpec::ElasticPlastic {
                    stiffness_factor,
                    damping_ratio,
                    twisting,
                    ..
                } = RollingSpec::elastic_plastic(0.0)
                else {
                    unreachable!("elastic_plastic makes the elastic-plastic variant")
                };
                Ok(RollingSpec::ElasticPlastic {
                    mu_r: keys::MU_R.get(mu_r)?,
                    stiffness_factor: keys::STIFFNESS_FACTOR
                        .get_or(r.stiffness_factor.as_ref(), stiffness_factor)?,
                    damping_ratio: keys::DAMPING_RATIO
                        .get_or(r.damping_ratio.as_ref(), damping_ratio)?,
                    twisting: r.twisting.unwrap_or(twisting),
                })
            }
            _ => Err(invalid(
                "rolling",
                "both or neither of crf and law",
                "give exactly one",
                "rolling = { crf = 10 } or rolling = { law = \"elastic-plastic\", mu_r = 0.1 }",
            )),
        }
    }

    fn resolve_consolidation(
        &self,
        geometry: Geometry,
    ) -> Result<ConsolidationParams, ExperimentError> {
        let c = &self.consolidation;
        let p = |key: &str, v: &Value| {
            ranged(
                key,
                v,
                Dim::Pressure,
                0.0,
                false,
                1e9,
                "Pa (stress must be > 0)",
            )
        };
        let iso = match &c.confining {
            Some(v) => Some(p("consolidation.confining", v)?),
            None => None,
        };
        let comp = |key: &str, v: &Option<Value>| -> Result<f64, ExperimentError> {
            match (v, iso) {
                (Some(v), _) => p(&format!("consolidation.{key}"), v),
                (None, Some(x)) => Ok(x),
                (None, None) => Err(invalid(
                    &format!("consolidation.{key}"),
                    "missing",
                    "no confining and no component given",
                    "confining = \"50 psi\" or sigma_xx/sigma_yy/sigma_zz",
                )),
            }
        };
        let target = StressTarget {
            xx: comp("sigma_xx", &c.sigma_xx)?,
            yy: comp("sigma_yy", &c.sigma_yy)?,
            zz: comp("sigma_zz", &c.sigma_zz)?,
        };
        if matches!(geometry, Geometry::Cylinder { .. }) && target.xx != target.yy {
            return Err(invalid(
                "consolidation.sigma_yy",
                target.yy,
                "a cylinder has one lateral stress",
                format!("equal to sigma_xx = {} Pa", target.xx),
            ));
        }
        // Every default is the parameter struct's own (the thesis's values).
        let d = ConsolidationParams::thesis(target);
        let max_target = target.xx.max(target.yy).max(target.zz);
        let increment = match &c.increment {
            Some(v) => ranged(
                "consolidation.increment",
                v,
                Dim::Pressure,
                0.0,
                false,
                max_target,
                "Pa (at most the largest target)",
            )?,
            None => d.increment.min(max_target),
        };
        let steps = |key: &str, v: Option<u64>, default: u64, hi: f64| {
            let n = v.unwrap_or(default);
            check(key, n as f64, n, 1.0, true, hi, "steps").map(|_| n)
        };
        let (ramp, calm_every) = c.resolve_ramp(&d)?;
        Ok(ConsolidationParams {
            target,
            increment,
            ramp,
            calm_every,
            increment_steps: steps(
                "consolidation.increment_steps",
                c.increment_steps,
                d.increment_steps,
                1e9,
            )?,
            tolerance: keys::TOLERANCE.get_or(c.tolerance.as_ref(), d.tolerance)?,
            unbalanced_force: keys::UNBALANCED_FORCE
                .get_or(c.unbalanced_force.as_ref(), d.unbalanced_force)?,
            max_strain_after_ramp: keys::MAX_STRAIN_AFTER_RAMP
                .get_or(c.max_strain_after_ramp.as_ref(), d.max_strain_after_ramp)?,
            check_interval: steps(
                "consolidation.check_interval",
                c.check_interval,
                d.check_interval,
                1e9,
            )?,
            max_steps: steps("consolidation.max_steps", c.max_steps, d.max_steps, 1e12)?,
            servo: ServoParams {
                alpha: keys::SERVO_ALPHA.get_or(c.servo_alpha.as_ref(), d.servo.alpha)?,
                max_speed: keys::SERVO_MAX_SPEED
                    .get_or(c.servo_max_speed.as_ref(), d.servo.max_speed)?,
            },
        })
    }

    fn resolve_shear(&self) -> Result<ShearParams, ExperimentError> {
        let s = &self.shear;
        let loading = match &s.rate {
            Value::Text(t) if parse_quantity(t, Dim::Velocity).is_ok() => {
                Loading::PlatenSpeed(ranged(
                    "shear.rate",
                    &s.rate,
                    Dim::Velocity,
                    0.0,
                    false,
                    100.0,
                    "m/s",
                )?)
            }
            Value::Text(t) if parse_quantity(t, Dim::StrainRate).is_ok() => {
                Loading::StrainRate(ranged(
                    "shear.rate",
                    &s.rate,
                    Dim::StrainRate,
                    0.0,
                    false,
                    1e4,
                    "1/s",
                )?)
            }
            v => {
                return Err(invalid(
                    "shear.rate",
                    v,
                    "not a speed or a strain rate",
                    format!(
                        "a platen speed ({}) or a strain rate ({})",
                        allowed_units(Dim::Velocity),
                        allowed_units(Dim::StrainRate)
                    ),
                ));
            }
        };
        let axial_strain = keys::AXIAL_STRAIN.get(&s.axial_strain)?;
        let max_steps = match s.max_steps {
            Some(n) => {
                check("shear.max_steps", n as f64, n, 1.0, true, 1e15, "steps")?;
                n
            }
            None => u64::MAX,
        };
        Ok(ShearParams {
            loading,
            axial_strain,
            max_steps,
        })
    }

    fn resolve_output(&self, target: f64) -> Result<OutputParams, ExperimentError> {
        let o = self.output.clone().unwrap_or(OutputSection {
            history_interval: None,
            snapshot_strains: None,
        });
        let defaults = OutputParams::default();
        let hi = o.history_interval.unwrap_or(defaults.history_interval);
        check(
            "output.history_interval",
            hi as f64,
            hi,
            1.0,
            true,
            1e12,
            "steps",
        )?;
        let snaps = match &o.snapshot_strains {
            Some(v) => {
                let mut out = Vec::new();
                for (k, s) in v.iter().enumerate() {
                    let x = ranged(
                        &format!("output.snapshot_strains[{k}]"),
                        s,
                        Dim::Dimensionless,
                        0.0,
                        false,
                        target,
                        "(up to shear.axial_strain)",
                    )?;
                    if out.last().is_some_and(|&l| x <= l) {
                        return Err(invalid(
                            &format!("output.snapshot_strains[{k}]"),
                            s,
                            "not increasing",
                            "strictly increasing strains",
                        ));
                    }
                    out.push(x);
                }
                out
            }
            None => defaults
                .snapshot_strains
                .into_iter()
                .filter(|&x| x <= target + 1e-12)
                .collect(),
        };
        Ok(OutputParams {
            history_interval: hi,
            snapshot_strains: snaps,
        })
    }

    fn resolve_membrane(&self, geometry: Geometry) -> Result<MembraneParams, ExperimentError> {
        let mut p = MembraneParams {
            reference_diameter: geometry.diameter(),
            ..MembraneParams::default()
        };
        if let Some(m) = &self.membrane {
            if let Some(s) = m.scheme {
                p.scheme = s;
            }
            if let Some(c) = &m.correction {
                p.correction = membrane_correction(c)?;
            }
            if let Some(u) = m.correction_use {
                p.correction_use = u;
            }
            if let Some(r) = m.refresh_interval {
                check(
                    "membrane.refresh_interval",
                    r as f64,
                    r,
                    1.0,
                    true,
                    1000.0,
                    "steps",
                )?;
                p.refresh_interval = r;
            }
            if let Some(t) = &m.thickness_factor {
                p.thickness_factor = keys::THICKNESS_FACTOR.get(t)?;
            }
            if let Some(f) = &m.slab_factor {
                p.slab_factor = Some(keys::SLAB_FACTOR.get(f)?);
            }
        }
        Ok(p)
    }
}

impl ConsolidationSection {
    /// `ramp`, `block_steps`, `stress_fraction`, `settle_steps` and `calm_every`. A file
    /// without `ramp` gets the fixed ramp without calm; the adaptive one takes its values
    /// from the thesis's (`d`).
    fn resolve_ramp(&self, d: &ConsolidationParams) -> Result<(Ramp, u64), ExperimentError> {
        let Ramp::Adaptive {
            block_steps,
            stress_fraction,
            settle_steps,
        } = Ramp::THESIS
        else {
            unreachable!("the thesis's ramp is adaptive")
        };
        let steps = |key: &str, v: Option<u64>, default: u64, lo: f64| {
            let n = v.unwrap_or(default);
            check(
                &format!("consolidation.{key}"),
                n as f64,
                n,
                lo,
                true,
                1e9,
                "steps",
            )
            .map(|_| n)
        };
        let ramp = match self.ramp.unwrap_or(RampChoice::Fixed) {
            RampChoice::Fixed => {
                for (key, given) in [
                    ("block_steps", self.block_steps.is_some()),
                    ("stress_fraction", self.stress_fraction.is_some()),
                    ("settle_steps", self.settle_steps.is_some()),
                ] {
                    if given {
                        return Err(invalid(
                            &format!("consolidation.{key}"),
                            "given",
                            "belongs to the adaptive ramp",
                            "ramp = \"adaptive\", or remove the key",
                        ));
                    }
                }
                Ramp::Fixed
            }
            RampChoice::Adaptive => Ramp::Adaptive {
                block_steps: steps("block_steps", self.block_steps, block_steps, 1.0)?,
                stress_fraction: match &self.stress_fraction {
                    Some(v) => ranged(
                        "consolidation.stress_fraction",
                        v,
                        Dim::Dimensionless,
                        0.0,
                        false,
                        1.0,
                        "(fraction of the platen target)",
                    )?,
                    None => stress_fraction,
                },
                settle_steps: steps("settle_steps", self.settle_steps, settle_steps, 0.0)?,
            },
        };
        let calm_default = match ramp {
            Ramp::Fixed => 0,
            Ramp::Adaptive { .. } => d.calm_every,
        };
        let calm = steps("calm_every", self.calm_every, calm_default, 0.0)?;
        Ok((ramp, calm))
    }
}

/// `membrane.correction`: `"thesis"`, `"none"` or `{ polynomial_kpa = [c0, c1, …] }`.
fn membrane_correction(c: &toml::Value) -> Result<MembraneCorrection, ExperimentError> {
    const KEY: &str = "membrane.correction";
    const ALLOWED: &str = "\"thesis\", \"none\", or { polynomial_kpa = [c0, c1, ...] } (1 to 8 finite coefficients, kPa, strain in %)";
    match c {
        toml::Value::String(s) if s == "thesis" => Ok(MembraneCorrection::Thesis),
        toml::Value::String(s) if s == "none" => Ok(MembraneCorrection::None),
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("polynomial_kpa") => {
            let coeffs: Option<Vec<f64>> = match &t["polynomial_kpa"] {
                toml::Value::Array(a) => a
                    .iter()
                    .map(|v| match v {
                        toml::Value::Float(x) => Some(*x),
                        toml::Value::Integer(i) => Some(*i as f64),
                        _ => None,
                    })
                    .collect(),
                _ => None,
            };
            match coeffs {
                Some(k) if !k.is_empty() && k.len() <= 8 && k.iter().all(|c| c.is_finite()) => {
                    Ok(MembraneCorrection::Polynomial { kpa_per_percent: k })
                }
                _ => Err(invalid(
                    "membrane.correction.polynomial_kpa",
                    cut(&t["polynomial_kpa"].to_string(), 80),
                    "bad coefficients",
                    ALLOWED,
                )),
            }
        }
        other => Err(invalid(
            KEY,
            cut(&other.to_string(), 80),
            "not a correction",
            ALLOWED,
        )),
    }
}

/// The key whose value must keep overlaps small: at the largest target stress σ a contact
/// between the largest grains carries about `σ d²`; a stiffness that lets it overlap more
/// than [`MAX_OVERLAP_AT_TARGET`] radii never carries the load (the run crawls through
/// millions of steps of interpenetration). Linear: `δ = F / k`; Hertz (docs/physics.md §2):
/// `δ = (3F / (4 E* √R*))^(2/3)` with `R* = r/2` and the engine's `E* = E / (2 (1 − ν²))`
/// (`sandpack_dem::law::pair_const`).
fn check_stiffness(m: &MaterialSpec, d: f64, t: &StressTarget) -> Result<(), ExperimentError> {
    let r = d / 2.0;
    let sigma = t.xx.max(t.yy).max(t.zz);
    let f = sigma * d * d;
    let over = |key: &str, shown: String, overlap: f64, least: String| {
        Err(invalid(
            key,
            shown,
            &format!(
                "at the largest target stress ({sigma:.4e} Pa) two of the largest grains would overlap {overlap:.3e} of their radius"
            ),
            format!("{least} (overlap ≤ {MAX_OVERLAP_AT_TARGET} r)"),
        ))
    };
    match m.elastic {
        Elastic::Linear { kn, wall_kn, .. } => {
            let least = f / (MAX_OVERLAP_AT_TARGET * r);
            for (key, k) in [("material.kn", kn), ("material.wall_stiffness", wall_kn)] {
                let overlap = f / k / r;
                if !(overlap <= MAX_OVERLAP_AT_TARGET) {
                    return over(
                        key,
                        format!("{k:e} N/m"),
                        overlap,
                        format!("at least {least:.3e} N/m"),
                    );
                }
            }
        }
        Elastic::Hertz {
            shear_modulus,
            poisson,
            ..
        } => {
            // The engine's own E* of two such grains (full Hertz–Mindlin, §2.2).
            let grain = Elasticity::Hertz {
                shear_modulus,
                poisson,
            };
            let law = ContactLaw::HertzMindlin;
            let e_star = match pair_const(
                &law,
                &ViscousDamping::None,
                &grain,
                &grain,
                0.0,
                0.0,
                false,
            )
            .law
            {
                PairLaw::Hertz { e_star, .. } => e_star,
                other => unreachable!("two Hertz grains under full Hertz–Mindlin give {other:?}"),
            };
            let overlap = (3.0 * f / (4.0 * e_star * (r / 2.0).sqrt())).powf(2.0 / 3.0) / r;
            if !(overlap <= MAX_OVERLAP_AT_TARGET) {
                // δ ∝ G^(-2/3): the modulus that brings the overlap down to the bound.
                let least = shear_modulus * (overlap / MAX_OVERLAP_AT_TARGET).powf(1.5);
                return over(
                    "material.shear_modulus",
                    format!("{shear_modulus:e} Pa"),
                    overlap,
                    format!("at least {least:.3e} Pa"),
                );
            }
        }
    }
    Ok(())
}

/// The overlap check of the stiffness (as for a generated specimen) with the largest radius
/// `r_max` (m) of an imported pack, whose grains are known only when it is read.
pub fn check_stiffness_for(exp: &Experiment, r_max: f64) -> Result<(), ExperimentError> {
    check_stiffness(
        &exp.material,
        2.0 * r_max,
        &exp.procedure.consolidation.target,
    )
}
