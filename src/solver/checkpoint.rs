//! The complete state of a [`Simulation`] for checkpoints and restart: what
//! a run needs to continue as if it had never stopped, bit for bit. Written
//! and read through [`crate::state`] on any `Write` / `Read`; the file is the
//! output layer's business ([`crate::io::checkpoint`]).
//!
//! A state is read into a simulation freshly built by [`Simulation::new`]
//! from the *same* scene: what is derived from the scene (grid, compiled
//! solids, species densities, face validity, initial fill reports) comes
//! from there, everything that evolves comes from the state. Every struct
//! is destructured field by field, so a field added later does not compile
//! until it is either written or marked as rebuilt/scratch here.

use super::{Balance, DtLimit, Simulation, Timers};
use crate::state::{StateError, StateReader, StateResult, StateWriter};

fn dt_limit_code(l: DtLimit) -> u64 {
    match l {
        DtLimit::MaxDt => 0,
        DtLimit::FluidCfl => 1,
        DtLimit::ParcelCfl => 2,
        DtLimit::Viscous => 3,
        DtLimit::Gate => 4,
        DtLimit::EndTime => 5,
    }
}

fn dt_limit_from(code: u64) -> StateResult<DtLimit> {
    Ok(match code {
        0 => DtLimit::MaxDt,
        1 => DtLimit::FluidCfl,
        2 => DtLimit::ParcelCfl,
        3 => DtLimit::Viscous,
        4 => DtLimit::Gate,
        5 => DtLimit::EndTime,
        c => {
            return Err(StateError::Mismatch(format!(
                "unknown time-step limit code {c}"
            )))
        }
    })
}

fn mismatch(
    what: &str,
    stored: impl std::fmt::Display,
    here: impl std::fmt::Display,
) -> StateError {
    StateError::Mismatch(format!(
        "{what}: {stored} in the stored state, {here} in this case"
    ))
}

impl Timers {
    /// Every field (destructured, so that none can be forgotten).
    fn fields(&mut self) -> [&mut f64; 8] {
        let Timers {
            mapping,
            packing,
            forces,
            fluid,
            pressure,
            push,
            monitors,
            output,
        } = self;
        [
            mapping, packing, forces, fluid, pressure, push, monitors, output,
        ]
    }
}

impl Balance {
    /// Every field: the counts and the masses (destructured, so that none can be forgotten).
    fn fields(&mut self) -> ([&mut u64; 3], [&mut f64; 3]) {
        let Balance {
            parcels_injected,
            parcels_exited,
            parcels_lost,
            mass_injected,
            mass_exited,
            mass_lost,
        } = self;
        (
            [parcels_injected, parcels_exited, parcels_lost],
            [mass_injected, mass_exited, mass_lost],
        )
    }
}

impl Simulation {
    /// Writes the complete evolving state (see the module documentation).
    pub fn save_state(&self, w: &mut StateWriter) -> std::io::Result<()> {
        let Simulation {
            // From the scene (restored by `Simulation::new`).
            scene: _,
            grid,
            valid: _,
            fills: _,
            rho_species,
            // Evolving state.
            geo,
            parcels,
            fluid,
            time,
            steps,
            dt,
            dt_limit,
            theta_p,
            theta_p_species,
            tau,
            theta_pf,
            solids_vel,
            stress_grad,
            packing,
            drag_diameter,
            timers,
            balance,
            monitors,
            // Rebuilt from the restored walls (with friction).
            wall_density: _,
            // Scratch of one step (collision damping).
            damping_rate: _,
            // Rebuilt from the restored walls.
            cell_norm: _,
            open_block: _,
            face_norm: _,
            // Scratch of one step: rewritten before being read.
            mobility: _,
            // Scratch of one step (every array rewritten before it is read;
            // the CG starts from zero).
            shear: _,
            dprime: _,
            accel: _,
            fric_scale: _,
            trial: _,
            trial_vel: _,
            exited: _,
            old_pos: _,
            // Set by each step before it is read.
            last_dt: _,
            fluid_snapshot: _,
            dep: _,
        } = self;
        w.tag("SIM")?;
        w.usize(grid.ncells())?;
        w.usize(rho_species.len())?;
        w.bool(fluid.is_some())?;
        w.bool(packing.is_some())?;
        w.f64(*time)?;
        w.u64(*steps)?;
        w.f64(*dt)?;
        w.u64(dt_limit_code(*dt_limit))?;
        let mut t = *timers;
        for v in t.fields() {
            w.f64(*v)?;
        }
        let mut b = *balance;
        let (counts, masses) = b.fields();
        for v in counts {
            w.u64(*v)?;
        }
        for v in masses {
            w.f64(*v)?;
        }
        geo.save_state(w)?;
        parcels.save_state(w)?;
        w.tag("GRIDSTAT")?;
        w.f64s(theta_p)?;
        for s in theta_p_species {
            w.f64s(s)?;
        }
        w.f64s(tau)?;
        w.f64s3(theta_pf)?;
        w.f64s3(solids_vel)?;
        w.f64s3(stress_grad)?;
        w.f64s(drag_diameter)?;
        if let Some(f) = fluid {
            f.save_state(w)?;
        }
        if let Some(p) = packing {
            p.save_state(w)?;
        }
        monitors.save_state(w)?;
        w.tag("SIMEND")
    }

    /// Reads a state written by [`Simulation::save_state`] for the same
    /// scene into `self`, a simulation just built by [`Simulation::new`].
    /// On error `self` is partly overwritten and must be dropped.
    pub fn restore_state(&mut self, r: &mut StateReader) -> StateResult<()> {
        r.tag("SIM")?;
        let nc = r.usize()?;
        if nc != self.grid.ncells() {
            return Err(mismatch("cells", nc, self.grid.ncells()));
        }
        let nsp = r.usize()?;
        if nsp != self.rho_species.len() {
            return Err(mismatch("species", nsp, self.rho_species.len()));
        }
        let (has_fluid, has_packing) = (r.bool()?, r.bool()?);
        if has_fluid != self.fluid.is_some() || has_packing != self.packing.is_some() {
            return Err(StateError::Mismatch(
                "the stored state and this case differ in fluid or particle stress".into(),
            ));
        }
        self.time = r.f64()?;
        self.steps = r.u64()?;
        self.dt = r.f64()?;
        self.dt_limit = dt_limit_from(r.u64()?)?;
        for v in self.timers.fields() {
            *v = r.f64()?;
        }
        let (counts, masses) = self.balance.fields();
        for v in counts {
            *v = r.u64()?;
        }
        for v in masses {
            *v = r.f64()?;
        }
        self.geo.restore_state(r)?;
        self.parcels.restore_state(r)?;
        if let Some(s) = self.parcels.species.iter().find(|&&s| s as usize >= nsp) {
            return Err(StateError::Mismatch(format!(
                "a parcel of species {s}, the case has {nsp}"
            )));
        }
        r.tag("GRIDSTAT")?;
        r.f64s_same(&mut self.theta_p, "solids fraction")?;
        for (s, v) in self.theta_p_species.iter_mut().enumerate() {
            r.f64s_same(v, &format!("solids fraction of species {s}"))?;
        }
        r.f64s_same(&mut self.tau, "particle stress")?;
        r.f64s3_same(&mut self.theta_pf, "face solids fraction")?;
        r.f64s3_same(&mut self.solids_vel, "face solids velocity")?;
        r.f64s3_same(&mut self.stress_grad, "stress gradient")?;
        r.f64s_same(&mut self.drag_diameter, "species drag diameters")?;
        if let Some(f) = self.fluid.as_mut() {
            f.restore_state(r)?;
        }
        // The mapping normalisers and the wall area follow the open fractions.
        self.refresh_open_fractions();
        if self.packing.is_some() {
            // The links follow the open fractions, which gates may have changed.
            let mut p = self.new_packing();
            p.restore_state(r)?;
            self.packing = Some(p);
        }
        self.monitors.restore_state(r)?;
        r.tag("SIMEND")
    }
}
