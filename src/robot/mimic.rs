//! `<mimic>` joints: a joint whose position is `multiplier · q_leader + offset`.
//!
//! A mimic joint that follows another mimic joint follows, in the end, that joint's first
//! leader: composing `q_a = k₁ q_b + c₁` and `q_b = k₂ q_c + c₂` gives
//! `q_a = k₁k₂ q_c + (k₁c₂ + c₁)`. The controller moves only independent joints; a
//! follower's own limits become limits of its leader:
//! `lower_f ≤ k q_l + c ≤ upper_f` ⇔ `q_l ∈ [(lower_f − c)/k, (upper_f − c)/k]` (ends
//! swapped for `k < 0`), and `|k q̇_l| ≤ v_f` ⇔ `|q̇_l| ≤ v_f/|k|`.

use super::model::{is_movable, ChainError};
use super::JointLimits;

/// How a joint's position follows an independent joint: `q = multiplier · q_leader +
/// offset`. An independent joint follows itself with multiplier 1 and offset 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coupling {
    /// The joint followed (an index whose meaning the holder says: a URDF joint index, or
    /// an index into the controller's joint vector).
    pub leader: usize,
    /// `multiplier` of `<mimic>` (composed along a chain of mimic joints).
    pub multiplier: f64,
    /// `offset` of `<mimic>` (composed along a chain of mimic joints).
    pub offset: f64,
}

impl Coupling {
    /// The coupling of an independent joint `leader` with itself.
    pub fn identity(leader: usize) -> Self {
        Self {
            leader,
            multiplier: 1.0,
            offset: 0.0,
        }
    }

    /// The follower's position for the leader's position `q_leader`.
    pub fn position(&self, q_leader: f64) -> f64 {
        self.multiplier * q_leader + self.offset
    }
}

/// The first leader of joint `ji` (a URDF joint index) when it is a `<mimic>` joint,
/// composed through every mimic joint on the way (`None` for a joint that is no mimic).
/// A leader that does not exist, a non-finite multiplier or offset, and mimic joints that
/// follow each other in a loop are errors.
pub(crate) fn first_leader(
    robot: &urdf_rs::Robot,
    ji: usize,
) -> Result<Option<Coupling>, ChainError> {
    let name = |j: usize| robot.joints[j].name.clone();
    let (mut multiplier, mut offset, mut cur) = (1.0, 0.0, ji);
    for _ in 0..=robot.joints.len() {
        let Some(m) = &robot.joints[cur].mimic else {
            if cur == ji {
                return Ok(None);
            }
            return Ok(Some(Coupling {
                leader: cur,
                multiplier,
                offset,
            }));
        };
        let (k, c) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
        if !(k.is_finite() && c.is_finite()) {
            return Err(ChainError::BadMimic {
                joint: name(cur),
                message: format!("multiplier {k} and offset {c} must be finite"),
            });
        }
        let lead = robot
            .joints
            .iter()
            .position(|j| j.name == m.joint)
            .ok_or_else(|| ChainError::BadMimic {
                joint: name(cur),
                message: format!("<mimic joint='{}'> names an unknown joint", m.joint),
            })?;
        if !is_movable(&robot.joints[lead].joint_type) {
            return Err(ChainError::BadMimic {
                joint: name(cur),
                message: format!(
                    "<mimic> follows '{}', which is not a movable joint",
                    m.joint
                ),
            });
        }
        offset += multiplier * c;
        multiplier *= k;
        cur = lead;
    }
    Err(ChainError::BadMimic {
        joint: name(ji),
        message: "<mimic> joints follow each other in a loop".into(),
    })
}

/// The leader's limits `leader` narrowed so that a follower with limits `follower` and
/// coupling `c` stays within its own: position range intersected with the follower's range
/// mapped back through `c`, velocity limit at most `v_f/|multiplier|`. `Err` names what
/// leaves no range.
pub(crate) fn constrain_leader(
    leader: JointLimits,
    follower: &JointLimits,
    c: &Coupling,
) -> Result<JointLimits, String> {
    let k = c.multiplier;
    let mut out = leader;
    if k == 0.0 {
        if c.offset < follower.lower || c.offset > follower.upper {
            return Err(format!(
                "multiplier 0 holds it at the offset {}, outside its limits [{}, {}]",
                c.offset, follower.lower, follower.upper
            ));
        }
        return Ok(out);
    }
    let (a, b) = (
        (follower.lower - c.offset) / k,
        (follower.upper - c.offset) / k,
    );
    let (lo, hi) = if k > 0.0 { (a, b) } else { (b, a) };
    out.lower = out.lower.max(lo);
    out.upper = out.upper.min(hi);
    if !(out.lower < out.upper) {
        return Err(format!(
            "its limits [{}, {}] through multiplier {k} and offset {} leave its leader no range (leader limits [{}, {}] would become [{}, {}])",
            follower.lower, follower.upper, c.offset, leader.lower, leader.upper, out.lower, out.upper
        ));
    }
    out.velocity = out.velocity.min(follower.velocity / k.abs());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lim(lower: f64, upper: f64, velocity: f64) -> JointLimits {
        JointLimits {
            lower,
            upper,
            velocity,
            effort: 10.0,
        }
    }

    fn robot(xml: &str) -> urdf_rs::Robot {
        urdf_rs::read_from_string(xml).unwrap()
    }

    const CHAIN: &str = r#"<robot name="r">
      <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" velocity="1" effort="1"/>
        <mimic joint="j1" multiplier="2" offset="0.5"/></joint>
      <joint name="j3" type="revolute"><parent link="c"/><child link="d"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" velocity="1" effort="1"/>
        <mimic joint="j2" multiplier="-3" offset="0.1"/></joint>
    </robot>"#;

    #[test]
    fn a_chain_of_mimics_composes_to_its_first_leader() {
        let r = robot(CHAIN);
        assert_eq!(first_leader(&r, 0).unwrap(), None);
        let c2 = first_leader(&r, 1).unwrap().unwrap();
        assert_eq!((c2.leader, c2.multiplier, c2.offset), (0, 2.0, 0.5));
        let c3 = first_leader(&r, 2).unwrap().unwrap();
        // q3 = −3 (2 q1 + 0.5) + 0.1 = −6 q1 − 1.4
        assert_eq!(c3.leader, 0);
        for q1 in [-0.7, 0.0, 0.3] {
            let q2 = c2.position(q1);
            assert!((c3.position(q1) - (-3.0 * q2 + 0.1)).abs() < 1e-12);
        }
    }

    #[test]
    fn mimic_loops_and_unknown_leaders_are_errors() {
        let looped = CHAIN.replace(
            r#"<limit lower="-1" upper="1" velocity="1" effort="1"/></joint>"#,
            r#"<limit lower="-1" upper="1" velocity="1" effort="1"/><mimic joint="j3"/></joint>"#,
        );
        let e = first_leader(&robot(&looped), 2).unwrap_err();
        assert!(e.to_string().contains("loop"), "{e}");
        let unknown = CHAIN.replace(r#"joint="j1" multiplier"#, r#"joint="nope" multiplier"#);
        let e = first_leader(&robot(&unknown), 1).unwrap_err();
        assert!(e.to_string().contains("'nope'"), "{e}");
    }

    #[test]
    fn follower_limits_bound_the_leader_so_the_follower_stays_inside() {
        let leader = lim(-2.0, 2.0, 1.5);
        let follower = lim(-0.3, 0.9, 0.8);
        for (k, c) in [(2.0, 0.1), (-0.5, 0.2), (1.0, 0.0), (-4.0, -0.1)] {
            let cp = Coupling {
                leader: 0,
                multiplier: k,
                offset: c,
            };
            let out = constrain_leader(leader, &follower, &cp).unwrap();
            assert!(out.lower >= leader.lower && out.upper <= leader.upper);
            // Every leader position in the narrowed range keeps the follower inside its
            // own, and the ends touch a limit of one of them.
            for t in 0..=20 {
                let q = out.lower + (out.upper - out.lower) * t as f64 / 20.0;
                let f = cp.position(q);
                assert!(f >= follower.lower - 1e-12 && f <= follower.upper + 1e-12);
            }
            for end in [out.lower, out.upper] {
                let f = cp.position(end);
                let on_follower =
                    (f - follower.lower).abs() < 1e-12 || (f - follower.upper).abs() < 1e-12;
                let on_leader = end == leader.lower || end == leader.upper;
                assert!(on_follower || on_leader, "k {k} c {c} end {end}");
            }
            assert!(out.velocity <= leader.velocity);
            assert!(k.abs() * out.velocity <= follower.velocity + 1e-12);
        }
    }

    #[test]
    fn a_follower_that_leaves_no_range_is_refused() {
        let cp = Coupling {
            leader: 0,
            multiplier: 1.0,
            offset: 5.0,
        };
        let e = constrain_leader(lim(-1.0, 1.0, 1.0), &lim(-1.0, 1.0, 1.0), &cp).unwrap_err();
        assert!(e.contains("no range"), "{e}");
        let held = Coupling {
            multiplier: 0.0,
            ..cp
        };
        assert!(constrain_leader(lim(-1.0, 1.0, 1.0), &lim(-1.0, 1.0, 1.0), &held).is_err());
        let inside = Coupling {
            offset: 0.5,
            ..held
        };
        let out = constrain_leader(lim(-1.0, 1.0, 1.0), &lim(-1.0, 1.0, 1.0), &inside).unwrap();
        assert_eq!(out, lim(-1.0, 1.0, 1.0));
    }
}
