//! Checkpoint state of the fluid (see [`crate::state`]).

use super::Fluid;
use crate::state::{StateReader, StateResult, StateWriter};

impl Fluid {
    /// Writes the fields that carry over from one step to the next.
    ///
    /// Not written, because each step recomputes them before use: the
    /// parcel sums (`beta`, `src`, `solids_coef`, `solids_flux`,
    /// `solids_mobility`, all set by the parcel-force stage before the fluid
    /// step) and the work arrays of the predictor and the pressure solve.
    /// The properties and boundaries come from the scene.
    pub fn save_state(&self, w: &mut StateWriter) -> std::io::Result<()> {
        // Destructured so that a new field cannot be forgotten here.
        let Fluid {
            rho: _,
            mu: _,
            slip: _,
            bc: _,
            u,
            p,
            theta_f,
            theta_ff,
            theta_ff_old,
            beta: _,
            src: _,
            solids_coef: _,
            solids_flux: _,
            solids_mobility: _,
            grad_p_old,
            grad_p,
            uhat: _,
            d: _,
            kf: _,
            rhs: _,
            pp: _,
            pcg: _,
            diag: _,
            mg: _,
            red: _,
            last_iterations,
            last_residual,
            pressure_seconds_last,
        } = self;
        w.tag("FLUID")?;
        w.f64s3(u)?;
        w.f64s(p)?;
        w.f64s(theta_f)?;
        w.f64s3(theta_ff)?;
        w.f64s3(theta_ff_old)?;
        w.f64s3(grad_p_old)?;
        w.f64s3(grad_p)?;
        w.usize(*last_iterations)?;
        w.f64(*last_residual)?;
        w.f64(*pressure_seconds_last)
    }

    /// Reads what [`Fluid::save_state`] wrote into a fluid built for the same scene.
    pub fn restore_state(&mut self, r: &mut StateReader) -> StateResult<()> {
        r.tag("FLUID")?;
        r.f64s3_same(&mut self.u, "fluid velocity")?;
        r.f64s_same(&mut self.p, "pressure")?;
        r.f64s_same(&mut self.theta_f, "fluid fraction")?;
        r.f64s3_same(&mut self.theta_ff, "face fluid fraction")?;
        r.f64s3_same(&mut self.theta_ff_old, "previous face fluid fraction")?;
        r.f64s3_same(&mut self.grad_p_old, "previous pressure gradient")?;
        r.f64s3_same(&mut self.grad_p, "pressure gradient")?;
        self.last_iterations = r.usize()?;
        self.last_residual = r.f64()?;
        self.pressure_seconds_last = r.f64()?;
        Ok(())
    }
}
