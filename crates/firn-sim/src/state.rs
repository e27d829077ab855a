//! The simulation's state as bytes ([`crate::snapshot`] has the layout): the whole state for
//! checkpoints, and the clock alone (everything but the particles) for checkpoints written in
//! parts, one per rank of a distributed run, whose particles are restored as runs of packed
//! records ([`crate::migrate`]).

use crate::error::SimError;
use crate::migrate::Part;
use crate::simulation::Simulation;
use crate::snapshot::{StateReader, StateWriter};

impl<const D: usize> Simulation<D> {
    /// Take every value of `other`'s state but its particles (time, step count, the maxima
    /// that set the next dt, guard limit, emitter debts, next id): a distributed run's rank 0
    /// puts the gathered particles of all ranks into a simulation of the whole scene and its
    /// own clock into it, to write the files one process would.
    pub fn copy_clock_from(&mut self, other: &Simulation<D>) {
        self.time = other.time;
        self.steps = other.steps;
        self.max_speed = other.max_speed;
        self.max_wave = other.max_wave;
        self.runaway = other.runaway;
        self.emit_debt.clone_from(&other.emit_debt);
        self.next_id = other.next_id;
        self.failed.clone_from(&other.failed);
    }

    /// The whole simulation state as bytes (see [`crate::snapshot`]). Restoring it with
    /// [`Simulation::restore_state`] into a simulation built from the same scene continues
    /// with the same bits as if the run had never stopped.
    pub fn save_state(&self) -> Vec<u8> {
        let mut w = StateWriter::default();
        self.write_clock(&mut w);
        w.u32(self.bodies.len() as u32);
        for b in &self.bodies {
            b.save(&mut w);
        }
        w.bytes
    }

    /// The state without the particles: the first bytes of [`Simulation::save_state`], the
    /// same on every rank of a distributed run. [`Simulation::restore_parts`] reads it.
    pub fn save_clock(&self) -> Vec<u8> {
        let mut w = StateWriter::default();
        self.write_clock(&mut w);
        w.bytes
    }

    fn write_clock(&self, w: &mut StateWriter) {
        w.u32(D as u32);
        w.f64(self.time);
        w.u64(self.steps);
        w.f32(self.max_speed);
        w.f32(self.max_wave);
        w.f32(self.runaway);
        w.u32(self.emit_debt.len() as u32);
        for d in &self.emit_debt {
            w.f64(*d);
        }
        w.u32(self.next_id);
    }

    /// Replace this simulation's state with one [`Simulation::save_state`] wrote for the same
    /// scene (same dimension, bodies, models and emitters); the particles are re-binned before
    /// the next step. On error the simulation is left unusable (it refuses further steps).
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), SimError> {
        let result = self.read_state(bytes);
        self.binned = false;
        self.restored(result)
    }

    /// Replace this simulation's state with the clock [`Simulation::save_clock`] wrote and,
    /// per body, the particles of `bodies[b]`: runs of records packed by
    /// [`crate::BodyDyn::pack`], in non-decreasing block order. The bodies are binned in
    /// exactly that order, which is how a one-process restore of the whole state would bin
    /// them. On error the simulation is left unusable.
    pub fn restore_parts(
        &mut self,
        clock: &[u8],
        bodies: &[Vec<Part<'_>>],
    ) -> Result<(), SimError> {
        let result = self.read_parts(clock, bodies);
        self.restored(result)
    }

    fn restored(&mut self, result: Result<(), String>) -> Result<(), SimError> {
        match result {
            Ok(()) => {
                self.failed = None;
                Ok(())
            }
            Err(reason) => {
                let e = SimError::Restore { reason };
                self.failed = Some(e.clone());
                self.binned = false;
                Err(e)
            }
        }
    }

    fn read_parts(&mut self, clock: &[u8], bodies: &[Vec<Part<'_>>]) -> Result<(), String> {
        let mut r = StateReader::new(clock);
        self.read_clock(&mut r)?;
        if !r.is_done() {
            return Err("trailing bytes after the clock".into());
        }
        if bodies.len() != self.bodies.len() {
            return Err(format!(
                "it has {} bodies and the scene {}",
                bodies.len(),
                self.bodies.len()
            ));
        }
        // Binned first, so that every particle held now is a hole the records fill.
        self.bin();
        for (b, parts) in self.bodies.iter_mut().zip(bodies) {
            b.assemble(parts)?;
        }
        self.check_ids()
    }

    fn read_clock(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let dim = r.u32("dimension")?;
        if dim as usize != D {
            return Err(format!("it is {dim}D and the scene is {D}D"));
        }
        self.time = r.f64("time")?;
        self.steps = r.u64("step count")?;
        self.max_speed = r.f32("max speed")?;
        self.max_wave = r.f32("max wave speed")?;
        self.runaway = r.f32("runaway speed")?;
        let emitters = r.u32("emitter count")? as usize;
        if emitters != self.emit_debt.len() {
            return Err(format!(
                "it has {emitters} emitters and the scene {}",
                self.emit_debt.len()
            ));
        }
        for d in &mut self.emit_debt {
            *d = r.f64("emitter debt")?;
        }
        self.next_id = r.u32("next particle id")?;
        Ok(())
    }

    fn read_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let mut r = StateReader::new(bytes);
        self.read_clock(&mut r)?;
        let bodies = r.u32("body count")? as usize;
        if bodies != self.bodies.len() {
            return Err(format!(
                "it has {bodies} bodies and the scene {}",
                self.bodies.len()
            ));
        }
        for b in &mut self.bodies {
            b.restore(&mut r)?;
        }
        if !r.is_done() {
            return Err("trailing bytes after the last body".into());
        }
        self.check_ids()
    }

    /// Every restored particle id is below the next id.
    fn check_ids(&self) -> Result<(), String> {
        for b in &self.bodies {
            if let Some(id) = b.ids().iter().find(|&&id| id >= self.next_id) {
                return Err(format!(
                    "body `{}` holds particle id {id}, not below the next id {}",
                    b.name(),
                    self.next_id
                ));
            }
        }
        Ok(())
    }
}
