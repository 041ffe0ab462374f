//! `<mimic>` joints that follow a controlled joint, in the kinematics and in the physics.
//!
//! Kinematics: the serial chain's joint vector is `q_full = M q + c` (`M` is n_full × n:
//! `M[col(i), i] = 1` for independent joint `i`, `M[col(f), leader(f)] = multiplier(f)`
//! for a follower `f`), so the Jacobian over the controlled joints is
//! `J = J_full M` — each follower's column, scaled by its multiplier, added to its
//! leader's. `k` propagates mimic positions only one level and only through its checked
//! setter, and its `dof()` and `jacobian` count every movable node, so `M` is applied here.
//!
//! Physics: each follower has its own multibody joint whose motor targets
//! `multiplier · q_leader + offset` at the leader's commanded velocity times the
//! multiplier; with the motor's position gain at one over the step, the follower lands on
//! its leader's coupled position at the end of every step in which the leader realises its
//! command. A leader that falls short (its motor at the effort limit) leaves the follower
//! `|multiplier| · Δq̇ · dt` off, made up at the next step (measured on the test arm: a
//! ramped command keeps the camera within 1e-6 of the kinematic model; a 1.2 rad/s step
//! from rest puts it 4e-4 rad off for two steps).

use super::{multibody_mut, Arm, JointHandles, Kind};
use crate::na::DMatrix;
use crate::robot::mimic::Coupling;
use crate::robot::model::Model;
use crate::robot::RobotError;
use rapier3d_f64::prelude::PhysicsWorld;

/// Position stiffness of a follower's motor (acceleration-based): its position gain
/// `s/(dt·s + d)` is `1/dt` (damping `d` = 0), its compliance `1/(dt²·s)` negligible.
pub(super) const FOLLOWER_STIFFNESS: f64 = 1e12;

/// The camera chain's joint vector from the controlled joints, and the Jacobian back.
pub(super) struct ChainMap {
    /// Per controlled joint: its column in the serial chain.
    columns: Vec<usize>,
    /// Followers on the serial chain: (column, coupling to a controlled joint).
    chain_followers: Vec<(usize, Coupling)>,
    /// Followers off the serial chain, in the whole tree (they move links only).
    off_chain: Vec<(k::Node<f64>, Coupling)>,
    /// Movable joints of the serial chain.
    full_dof: usize,
}

impl ChainMap {
    /// The map of `model`'s camera chain; off-chain followers looked up in `full_chain`.
    pub fn new(model: &Model, full_chain: &k::Chain<f64>) -> Self {
        let mut columns = vec![0; model.independent.len()];
        let mut chain_followers = Vec::new();
        for (col, (&ji, c)) in model.path_joints.iter().zip(&model.coupling).enumerate() {
            if model.robot.joints[ji].mimic.is_none() {
                columns[c.leader] = col;
            } else {
                chain_followers.push((col, *c));
            }
        }
        let off_chain = model
            .followers
            .iter()
            .filter(|f| !model.path_joints.contains(&f.joint))
            .filter_map(|f| {
                let node = full_chain.find(&model.robot.joints[f.joint].name)?;
                Some((node.clone(), f.coupling))
            })
            .collect();
        Self {
            columns,
            chain_followers,
            off_chain,
            full_dof: model.path_joints.len(),
        }
    }

    /// `q_full = M q + c`: the serial chain's joint positions for controlled joints `q`
    /// (each controlled joint's value copied unchanged).
    pub fn expand(&self, q: &[f64]) -> Vec<f64> {
        let mut full = vec![0.0; self.full_dof];
        for (&col, &qi) in self.columns.iter().zip(q) {
            full[col] = qi;
        }
        for (col, c) in &self.chain_followers {
            full[*col] = c.position(q[c.leader]);
        }
        full
    }

    /// Put the followers off the serial chain at their leaders' coupled positions.
    pub fn place_off_chain(&self, q: &[f64]) {
        for (node, c) in &self.off_chain {
            node.set_joint_position_unchecked(c.position(q[c.leader]));
        }
    }

    /// `J = J_full M`: the 6×n_full Jacobian of the serial chain over the controlled
    /// joints (a controlled joint's column copied, each follower's added times its
    /// multiplier); `J_full` itself when no follower is on the chain (`M = I`).
    pub fn reduce(&self, full: DMatrix<f64>) -> DMatrix<f64> {
        if self.chain_followers.is_empty() {
            return full;
        }
        let mut j = DMatrix::zeros(full.nrows(), self.columns.len());
        for (i, &col) in self.columns.iter().enumerate() {
            j.set_column(i, &full.column(col));
        }
        for (col, c) in &self.chain_followers {
            let mut lead = j.column_mut(c.leader);
            lead.axpy(c.multiplier, &full.column(*col), 1.0);
        }
        j
    }
}

/// A joint the physics drives to follow a controlled joint.
pub(super) struct FollowerJoint {
    /// Its coupling to a controlled joint (an index into `q`).
    pub coupling: Coupling,
    /// Revolute or prismatic.
    pub kind: Kind,
    /// Its multibody link id.
    pub link_id: usize,
    /// Its index in the generalised coordinates.
    pub dof_id: usize,
    /// Its motor's maximum force (own effort limit).
    pub effort: f64,
}

/// The [`FollowerJoint`]s of `model`'s followers in the inserted multibody.
pub(super) fn follower_table(
    world: &PhysicsWorld,
    model: &Model,
    joint_of: &JointHandles,
) -> Result<Vec<FollowerJoint>, RobotError> {
    model
        .followers
        .iter()
        .map(|f| {
            let missing = || {
                model.invalid(
                    format!("joint '{}'", model.robot.joints[f.joint].name),
                    "missing in multibody".into(),
                )
            };
            let (h, kind) = *joint_of.get(&f.joint).ok_or_else(missing)?;
            let (mb, link_id) = world.multibody_joints.get(h).ok_or_else(missing)?;
            let link = mb.link(link_id).ok_or_else(missing)?;
            Ok(FollowerJoint {
                coupling: f.coupling,
                kind,
                link_id,
                dof_id: link.assembly_id(),
                effort: f.limits.effort,
            })
        })
        .collect()
}

impl Arm {
    /// Set every follower's motor for one step: target `multiplier · q_leader + offset`
    /// at velocity `multiplier · q̇_leader`, where `q̇_leader` is the leader's command
    /// `qdot` as its motor will realise it (clamped to its velocity limit, and so that it
    /// stops at its position limits within the step).
    pub(super) fn drive_followers(&mut self, qdot: &[f64]) {
        if self.physics.followers.is_empty() {
            return;
        }
        let dt = self.physics.dt;
        let mb = multibody_mut(
            &mut self.physics.world.multibody_joints,
            self.physics.handles[0],
        );
        for f in &self.physics.followers {
            let l = f.coupling.leader;
            let Some(leader) = mb.link(self.physics.link_ids[l]) else {
                continue;
            };
            let q_l = leader.joint.coords()[self.joints.kinds[l].coord()];
            let lim = &self.joints.limits[l];
            let mut v_l = qdot[l].clamp(-lim.velocity, lim.velocity);
            if lim.is_bounded() {
                v_l = v_l.clamp((lim.lower - q_l) / dt, (lim.upper - q_l) / dt);
            }
            let target = f.coupling.position(q_l);
            if let Some(link) = mb.link_mut(f.link_id) {
                link.joint.data.set_motor(
                    f.kind.axis(),
                    target,
                    f.coupling.multiplier * v_l,
                    FOLLOWER_STIFFNESS,
                    0.0,
                );
            }
        }
    }

    /// Teleport the followers to their leaders' coupled positions for controlled joints
    /// `q`: their entries of the multibody displacement `disp`, and their motors at rest
    /// on that position.
    pub(super) fn place_followers(&mut self, q: &[f64], disp: &mut [f64]) {
        let mb = multibody_mut(
            &mut self.physics.world.multibody_joints,
            self.physics.handles[0],
        );
        for f in &self.physics.followers {
            let target = f.coupling.position(q[f.coupling.leader]);
            if let Some(link) = mb.link_mut(f.link_id) {
                let cur = link.joint.coords()[f.kind.coord()];
                disp[f.dof_id] = target - cur;
                link.joint
                    .data
                    .set_motor(f.kind.axis(), target, 0.0, FOLLOWER_STIFFNESS, 0.0);
            }
        }
    }
}
