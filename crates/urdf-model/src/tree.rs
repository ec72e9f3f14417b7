//! The URDF's kinematic tree: one root, one parent joint per link, and the actuated chain in it.

use std::collections::HashMap;

use crate::error::{Source, UrdfError};

/// Links and joints by index, with the tree's structure.
pub(crate) struct Tree<'r> {
    pub robot: &'r urdf_rs::Robot,
    pub link_index: HashMap<&'r str, usize>,
    pub joint_index: HashMap<&'r str, usize>,
    /// The joint whose child each link is (None for the root).
    pub parent_joint: Vec<Option<usize>>,
    /// Joints from the root outwards (breadth first): every joint after its parent link's
    /// parent joint.
    pub order: Vec<usize>,
}

pub(crate) fn is_movable(j: &urdf_rs::Joint) -> bool {
    j.joint_type != urdf_rs::JointType::Fixed
}

impl<'r> Tree<'r> {
    pub fn new(robot: &'r urdf_rs::Robot, src: &Source<'_>) -> Result<Self, UrdfError> {
        let mut link_index = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(src.error(
                    &[("link", Some(&l.name))],
                    format!("link \"{}\"", l.name),
                    "defined twice".into(),
                ));
            }
        }
        if robot.links.is_empty() {
            return Err(src.plain("", "the robot has no <link>".into()));
        }
        let mut joint_index = HashMap::new();
        let mut parent_joint = vec![None; robot.links.len()];
        let mut children = vec![Vec::new(); robot.links.len()];
        for (i, j) in robot.joints.iter().enumerate() {
            let at = |sub: &'static str, attr: &str, name: &str, reason: &str| {
                src.error(
                    &[("joint", Some(&j.name)), (sub, None)],
                    format!("joint \"{}\": <{sub} {attr}=\"{name}\">", j.name),
                    reason.to_string(),
                )
            };
            if joint_index.insert(j.name.as_str(), i).is_some() {
                return Err(src.error(
                    &[("joint", Some(&j.name))],
                    format!("joint \"{}\"", j.name),
                    "defined twice".into(),
                ));
            }
            let Some(&p) = link_index.get(j.parent.link.as_str()) else {
                return Err(at("parent", "link", &j.parent.link, "no such link"));
            };
            let Some(&c) = link_index.get(j.child.link.as_str()) else {
                return Err(at("child", "link", &j.child.link, "no such link"));
            };
            if let Some(other) = parent_joint[c] {
                let other: &urdf_rs::Joint = &robot.joints[other];
                return Err(at(
                    "child",
                    "link",
                    &j.child.link,
                    &format!(
                        "link \"{}\" is already the child of joint \"{}\": a URDF is a tree",
                        j.child.link, other.name
                    ),
                ));
            }
            parent_joint[c] = Some(i);
            children[p].push(i);
        }
        let roots: Vec<usize> = (0..robot.links.len()).filter(|&l| parent_joint[l].is_none()).collect();
        let &[root] = roots.as_slice() else {
            let names: Vec<&str> = roots.iter().map(|&l| robot.links[l].name.as_str()).collect();
            return Err(src.plain(
                "",
                if names.is_empty() {
                    "no root link (the joints form a loop)".into()
                } else {
                    format!("{} root links ({}): a URDF tree has one", names.len(), names.join(", "))
                },
            ));
        };
        // Breadth first from the root; links never reached hang in a loop.
        let mut order = Vec::with_capacity(robot.joints.len());
        let mut queue = std::collections::VecDeque::from([root]);
        while let Some(l) = queue.pop_front() {
            for &j in &children[l] {
                order.push(j);
                queue.push_back(link_index[robot.joints[j].child.link.as_str()]);
            }
        }
        if order.len() != robot.joints.len() {
            let lost = robot
                .joints
                .iter()
                .find(|j| !order.contains(&joint_index[j.name.as_str()]))
                .map(|j| j.name.as_str())
                .unwrap_or("?");
            return Err(src.error(
                &[("joint", Some(lost))],
                format!("joint \"{lost}\""),
                "not connected to the root link (the joints form a loop)".into(),
            ));
        }
        Ok(Self {
            robot,
            link_index,
            joint_index,
            parent_joint,
            order,
        })
    }

    pub fn joint(&self, j: usize) -> &'r urdf_rs::Joint {
        &self.robot.joints[j]
    }

    pub fn parent_link(&self, j: usize) -> usize {
        self.link_index[self.robot.joints[j].parent.link.as_str()]
    }

    pub fn child_link(&self, j: usize) -> usize {
        self.link_index[self.robot.joints[j].child.link.as_str()]
    }

    /// Whether joint `a` lies on the path from the root to joint `b` (a != b).
    pub fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut l = self.parent_link(b);
        while let Some(j) = self.parent_joint[l] {
            if j == a {
                return true;
            }
            l = self.parent_link(j);
        }
        false
    }

    /// The movable joints, root outwards.
    pub fn movable(&self) -> Vec<usize> {
        self.order
            .iter()
            .copied()
            .filter(|&j| is_movable(self.joint(j)))
            .collect()
    }

    /// The actuated chain: the named joints (which must exist, be movable and follow each other
    /// from the base outwards), or by default every movable joint, which must then form one
    /// chain.
    pub fn chain(&self, names: Option<&[String]>, src: &Source<'_>) -> Result<Vec<usize>, UrdfError> {
        let movable = self.movable();
        let movable_names = || {
            movable
                .iter()
                .map(|&j| format!("\"{}\"", self.joint(j).name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let Some(names) = names else {
            for w in movable.windows(2) {
                if !self.is_ancestor(w[0], w[1]) {
                    // Suggest the joints before the branch point.
                    let before: Vec<String> = movable
                        .iter()
                        .filter(|&&a| self.is_ancestor(a, w[0]) && self.is_ancestor(a, w[1]))
                        .map(|&a| format!("\"{}\"", self.joint(a).name))
                        .collect();
                    let hint = if before.is_empty() {
                        String::new()
                    } else {
                        format!(
                            ", e.g. joints = [{}] (the movable joints before the branch)",
                            before.join(", ")
                        )
                    };
                    return Err(src.plain(
                        "",
                        format!(
                            "the movable joints do not form one chain (\"{}\" and \"{}\" are on \
                             different branches); name the actuated chain with `joints`{hint}",
                            self.joint(w[0]).name,
                            self.joint(w[1]).name,
                        ),
                    ));
                }
            }
            return Ok(movable);
        };
        let mut chain = Vec::with_capacity(names.len());
        for n in names {
            let Some(&j) = self.joint_index.get(n.as_str()) else {
                return Err(src.plain(
                    "joints",
                    format!("unknown joint \"{n}\"; the movable joints are {}", movable_names()),
                ));
            };
            if !is_movable(self.joint(j)) {
                return Err(src.plain(
                    "joints",
                    format!("joint \"{n}\" is fixed; only movable joints can be actuated"),
                ));
            }
            if chain.contains(&j) {
                return Err(src.plain("joints", format!("joint \"{n}\" is named twice")));
            }
            if let Some(&prev) = chain.last() {
                if !self.is_ancestor(prev, j) {
                    let prev = &self.joint(prev).name;
                    return Err(src.plain(
                        "joints",
                        if self.is_ancestor(j, *chain.last().unwrap()) {
                            format!(
                                "\"{n}\" comes before \"{prev}\" from the base: list the chain \
                                 from the base outwards"
                            )
                        } else {
                            format!("\"{prev}\" and \"{n}\" are on different branches of the tree")
                        },
                    ));
                }
            }
            chain.push(j);
        }
        Ok(chain)
    }
}
