//! A planar kinematic chain on rapier's reduced-coordinate (multibody) joints.
//!
//! Impulse joints lose energy and drift at the time steps these systems use (0.02–0.05 s);
//! multibody joints integrate the joint coordinates themselves, so the chain keeps its energy
//! and its links never separate. Colliders are not needed: mass properties are given directly.

use rapier2d::prelude::*;

use crate::error::{Error, Result};

/// The kind of a link's single degree of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Dof {
    /// Translation along the parent's x axis.
    Slider,
    /// Rotation, counter-clockwise positive.
    Hinge,
}

impl Dof {
    /// Index of the coordinate in rapier's per-joint `SpatialVector` (x, y, angle).
    fn coord_index(self) -> usize {
        match self {
            Dof::Slider => 0,
            Dof::Hinge => 2,
        }
    }
}

/// One moving body of the chain: where its joint sits on the parent, its mass, the centre of
/// mass relative to the joint, and the rotational inertia about the centre of mass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinkSpec {
    pub dof: Dof,
    /// The joint's position in the parent's frame (the base's, or the previous link's with its
    /// origin at that link's joint).
    pub anchor: [f64; 2],
    pub mass: f64,
    pub com: [f64; 2],
    pub inertia: f64,
    /// Viscous damping of the joint (force or torque per unit of joint speed).
    pub damping: f64,
}

/// A rapier world holding a fixed base and a serial chain of one-degree-of-freedom links.
pub(crate) struct Chain {
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    joints: Vec<MultibodyJointHandle>,
    dofs: Vec<Dof>,
    ndofs: usize,
}

impl Chain {
    /// Builds the chain; each link's joint sits at its `anchor` in the parent's frame and at
    /// the origin of its own.
    pub fn new(gravity: f64, dt: f64, substeps: usize, links: &[LinkSpec]) -> Result<Self> {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -gravity as Real);
        world.integration_parameters.dt = dt as Real;
        world.integration_parameters.num_solver_iterations = substeps;
        let base = world.bodies.insert(RigidBodyBuilder::fixed());
        let mut parent = base;
        let mut bodies = Vec::with_capacity(links.len());
        let mut joints = Vec::with_capacity(links.len());
        for link in links {
            let props = MassProperties::new(
                Vector::new(link.com[0] as Real, link.com[1] as Real),
                link.mass as Real,
                link.inertia as Real,
            );
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .additional_mass_properties(props)
                    .can_sleep(false),
            );
            let anchor = Vector::new(link.anchor[0] as Real, link.anchor[1] as Real);
            let joint: GenericJoint = match link.dof {
                Dof::Slider => PrismaticJointBuilder::new(Vector::X)
                    .local_anchor1(anchor)
                    .build()
                    .into(),
                Dof::Hinge => RevoluteJointBuilder::new()
                    .local_anchor1(anchor)
                    .build()
                    .into(),
            };
            let handle = world
                .multibody_joints
                .insert(parent, body, joint, true)
                .ok_or_else(|| Error::Physics("rapier refused a multibody joint".into()))?;
            bodies.push(body);
            joints.push(handle);
            parent = body;
        }
        let mut chain = Chain {
            world,
            bodies,
            joints,
            dofs: links.iter().map(|l| l.dof).collect(),
            ndofs: links.len(),
        };
        // The first forward-kinematics pass turns the fixed base into a fixed root, which
        // removes its free degrees of freedom from the generalized coordinates.
        chain.with_multibody(|mb, bodies| {
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
        })?;
        let damping: Vec<f64> = links.iter().map(|l| l.damping).collect();
        chain.set_damping(&damping)?;
        Ok(chain)
    }

    fn with_multibody<R>(
        &mut self,
        f: impl FnOnce(&mut Multibody, &mut RigidBodySet) -> R,
    ) -> Result<R> {
        let handle = *self
            .joints
            .first()
            .ok_or_else(|| Error::Physics("chain has no joint".into()))?;
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut_internal(handle)
            .ok_or_else(|| Error::Physics("multibody vanished from the world".into()))?;
        Ok(f(mb, &mut self.world.bodies))
    }

    /// The multibody holding link `i` and that link.
    fn link(&self, i: usize) -> Result<(&Multibody, &MultibodyLink)> {
        let handle = self
            .joints
            .get(i)
            .ok_or_else(|| Error::Physics(format!("chain has no link {i}")))?;
        let (mb, link_id) = self
            .world
            .multibody_joints
            .get(*handle)
            .ok_or_else(|| Error::Physics("multibody vanished from the world".into()))?;
        let link = mb
            .link(link_id)
            .ok_or_else(|| Error::Physics("multibody link vanished".into()))?;
        Ok((mb, link))
    }

    fn assembly_ids(&self) -> Result<Vec<usize>> {
        (0..self.ndofs)
            .map(|i| self.link(i).map(|(_, l)| l.assembly_id()))
            .collect()
    }

    /// Sets the joints' viscous damping (rapier applies it implicitly, which stays stable for
    /// any damping at any time step).
    pub fn set_damping(&mut self, damping: &[f64]) -> Result<()> {
        let ids = self.assembly_ids()?;
        self.with_multibody(|mb, _| {
            let d = mb.damping_mut();
            for (id, value) in ids.iter().zip(damping) {
                if let Some(slot) = d.get_mut(*id) {
                    *slot = *value as Real;
                }
            }
        })
    }

    /// Joint coordinates and speeds of the first `N` links, in chain order.
    pub fn state<const N: usize>(&self) -> Result<([f64; N], [f64; N])> {
        let mut q = [0.0; N];
        let mut v = [0.0; N];
        if N > self.ndofs {
            return Err(Error::Physics(format!(
                "chain has {} links, not {N}",
                self.ndofs
            )));
        }
        for (i, (qi, vi)) in q.iter_mut().zip(&mut v).enumerate() {
            let (mb, link) = self.link(i)?;
            *qi = link.joint().coords()[self.dofs[i].coord_index()] as f64;
            let speed = mb
                .generalized_velocity()
                .get(link.assembly_id())
                .copied()
                .ok_or_else(|| Error::Physics("multibody velocity index out of range".into()))?;
            *vi = speed as f64;
        }
        Ok((q, v))
    }

    fn coordinates(&self) -> Result<Vec<f64>> {
        (0..self.ndofs)
            .map(|i| {
                self.link(i)
                    .map(|(_, l)| l.joint().coords()[self.dofs[i].coord_index()] as f64)
            })
            .collect()
    }

    /// Moves the chain to joint coordinates `q` with joint speeds `v`.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) -> Result<()> {
        let q_now = self.coordinates()?;
        let ids = self.assembly_ids()?;
        let ndofs = self.ndofs;
        self.with_multibody(|mb, bodies| {
            let mut disp: Vec<Real> = vec![0.0; ndofs];
            for (((id, target), now), speed) in ids.iter().zip(q).zip(&q_now).zip(v) {
                if let Some(d) = disp.get_mut(*id) {
                    *d = (*target - *now) as Real;
                }
                if let Some(s) = mb.generalized_velocity_mut().get_mut(*id) {
                    *s = *speed as Real;
                }
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(bodies, false);
            mb.update_rigid_bodies(bodies, true);
        })
    }

    /// Sets the external force (x, y) and torque acting on link `i` during the next step.
    pub fn set_load(&mut self, i: usize, force: [f64; 2], torque: f64) -> Result<()> {
        let handle = *self
            .bodies
            .get(i)
            .ok_or_else(|| Error::Physics(format!("chain has no link {i}")))?;
        let body = self
            .world
            .bodies
            .get_mut(handle)
            .ok_or_else(|| Error::Physics("rigid body vanished from the world".into()))?;
        body.reset_forces(false);
        body.reset_torques(false);
        body.add_force(Vector::new(force[0] as Real, force[1] as Real), false);
        body.add_torque(torque as Real, false);
        Ok(())
    }

    /// Advances the world by one time step.
    pub fn step(&mut self) {
        self.world.step();
    }
}
