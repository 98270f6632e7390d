//! Shared by the integration tests and benches: the default LWR read from its robot
//! file (a minimal reader: the checks live in Python), one-joint arms, random
//! physically consistent robots and states from a small deterministic PRNG, and an
//! MDH chain written directly from docs/model.md §2 (independent of the crate's recursions).
#![allow(dead_code)]

use lwrsim_core::robot::{transform, PARAMS_PER_JOINT, PARAM_NAMES};
use lwrsim_core::{Joint, JointType, Limits, LinkParameters, Mdh, Robot};
use nalgebra::{Matrix3, Matrix4, UnitQuaternion, Vector3, Vector4};

/// The default LWR with another tool transform: a translation `tool_z` along z_7
/// (0.078 m is the real robot's flange).
pub fn lwr4_with_tool(tool_z: f64) -> Robot {
    let r = lwr4();
    let tool = transform(&Matrix3::identity(), &Vector3::new(0.0, 0.0, tool_z));
    Robot::new(r.name.clone(), r.joints().to_vec(), r.gravity(), *r.base(), tool).unwrap()
}

/// `robot` with no drive inertia and ZZ = -10 on every link: A(q) is not positive
/// definite (a non-physical parameter set the forward dynamics must refuse).
pub fn non_physical(robot: &Robot) -> Robot {
    use lwrsim_core::robot::param::{IA, ZZ};
    let mut chi = robot.parameters();
    for j in 0..robot.dof() {
        chi[j * PARAMS_PER_JOINT + IA] = 0.0;
        chi[j * PARAMS_PER_JOINT + ZZ] = -10.0;
    }
    robot.with_parameters(&chi).unwrap()
}

/// SplitMix64: tiny, deterministic, good enough for test inputs.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }

    pub fn rotation(&mut self) -> Matrix3<f64> {
        let v = Vector4::new(
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
        );
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(v + Vector4::new(0.0, 0.0, 0.0, 1e-3)))
            .to_rotation_matrix()
            .into_inner()
    }

    pub fn transform(&mut self) -> Matrix4<f64> {
        let p = Vector3::new(self.uniform(-0.5, 0.5), self.uniform(-0.5, 0.5), self.uniform(-0.5, 0.5));
        transform(&self.rotation(), &p)
    }
}

/// 17 physically consistent standard parameters: principal moments (y+z, x+z, x+y)
/// of positive x, y, z meet the triangle inequality strictly; the tensor is rotated
/// at random and moved from the centre of mass to O_j.
pub fn random_link(rng: &mut Rng) -> [f64; PARAMS_PER_JOINT] {
    use lwrsim_core::robot::param::*;
    let m = rng.uniform(0.5, 5.0);
    let c = Vector3::new(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2));
    let (x, y, z) = (rng.uniform(0.001, 0.05), rng.uniform(0.001, 0.05), rng.uniform(0.001, 0.05));
    let r = rng.rotation();
    let i_c = r * Matrix3::from_diagonal(&Vector3::new(y + z, x + z, x + y)) * r.transpose();
    let j_o = i_c + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
    let mut chi = [0.0; PARAMS_PER_JOINT];
    chi[IA] = rng.uniform(0.0, 3.0);
    chi[FVM] = rng.uniform(0.0, 10.0);
    chi[FCM] = rng.uniform(0.0, 10.0);
    chi[OFFM] = rng.uniform(-1.0, 1.0);
    chi[XX] = j_o[(0, 0)];
    chi[XY] = j_o[(0, 1)];
    chi[XZ] = j_o[(0, 2)];
    chi[YY] = j_o[(1, 1)];
    chi[YZ] = j_o[(1, 2)];
    chi[ZZ] = j_o[(2, 2)];
    chi[MX] = m * c.x;
    chi[MY] = m * c.y;
    chi[MZ] = m * c.z;
    chi[M] = m;
    chi[FVL] = rng.uniform(0.0, 2.0);
    chi[FCL] = rng.uniform(0.0, 2.0);
    chi[OFFL] = rng.uniform(-1.0, 1.0);
    chi
}

/// A random n-joint robot: every MDH constant non-zero, joint `prismatic` (if any)
/// prismatic, random base and tool transforms, gravity of random direction.
pub fn random_robot(rng: &mut Rng, n: usize, prismatic: Option<usize>) -> Robot {
    let joints = (0..n)
        .map(|j| Joint {
            name: format!("q{}", j + 1),
            mdh: Mdh {
                joint_type: if prismatic == Some(j) { JointType::Prismatic } else { JointType::Revolute },
                alpha: rng.uniform(-3.0, 3.0),
                d: rng.uniform(-0.3, 0.3),
                theta_offset: rng.uniform(-3.0, 3.0),
                r_offset: rng.uniform(-0.3, 0.3),
            },
            params: LinkParameters::from_array(&random_link(rng)),
            limits: Limits::default(),
        })
        .collect();
    let g = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), -9.81);
    Robot::new("random", joints, g, rng.transform(), rng.transform()).expect("valid random robot")
}

/// A random state: q, q̇, q̈ in ranges typical of an arm in motion.
pub fn random_state(rng: &mut Rng, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    (rng.vec(n, -3.0, 3.0), rng.vec(n, -2.0, 2.0), rng.vec(n, -5.0, 5.0))
}

/// j-1Tj written out as in docs/model.md §2.
pub fn mdh_matrix(alpha: f64, d: f64, theta: f64, r: f64) -> Matrix4<f64> {
    let (ca, sa, ct, st) = (alpha.cos(), alpha.sin(), theta.cos(), theta.sin());
    Matrix4::new(
        ct,
        -st,
        0.0,
        d, //
        ca * st,
        ca * ct,
        -sa,
        -r * sa, //
        sa * st,
        sa * ct,
        ca,
        r * ca, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// World transforms AT0·0Tj of every frame j = 1..n, by the plain matrix product.
pub fn frames(robot: &Robot, q: &[f64]) -> Vec<Matrix4<f64>> {
    let mut t = *robot.base();
    robot
        .joints()
        .iter()
        .zip(q)
        .map(|(j, &qj)| {
            let m = &j.mdh;
            let (theta, r) = match m.joint_type {
                JointType::Revolute => (qj + m.theta_offset, m.r_offset),
                JointType::Prismatic => (m.theta_offset, qj + m.r_offset),
            };
            t *= mdh_matrix(m.alpha, m.d, theta, r);
            t
        })
        .collect()
}

pub fn max_abs(x: impl IntoIterator<Item = f64>) -> f64 {
    x.into_iter().fold(0.0, |a, b| a.max(b.abs()))
}

/// The default robot, read from python/lwrsim/data/robots/kuka_lwr4.toml (the file
/// the package ships), so the Rust tests check the same numbers.
pub fn lwr4() -> Robot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/lwrsim/data/robots/kuka_lwr4.toml");
    let text = std::fs::read_to_string(path).expect("robot file readable");
    let doc: toml::Table = text.parse().expect("robot file is valid TOML");
    let num = |t: &toml::Table, k: &str| -> Option<f64> {
        t.get(k).map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).expect(k))
    };
    let angle = |t: &toml::Table, k: &str| -> f64 {
        num(t, k).or_else(|| num(t, &format!("{k}_deg")).map(f64::to_radians)).unwrap_or(0.0)
    };
    let fixed = |key: &str| -> Matrix4<f64> {
        let Some(t) = doc.get(key).and_then(|v| v.as_table()) else { return Matrix4::identity() };
        let v3 = |k: &str| -> [f64; 3] {
            t.get(k).and_then(|v| v.as_array()).map_or([0.0; 3], |a| {
                let x: Vec<f64> =
                    a.iter().map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap()).collect();
                [x[0], x[1], x[2]]
            })
        };
        let p = v3("translation");
        let mut th = v3("bryant");
        if t.contains_key("bryant_deg") {
            th = v3("bryant_deg").map(f64::to_radians);
        }
        let r = lwrsim_core::kinematics::bryant_to_rotation(&th);
        transform(&r, &Vector3::new(p[0], p[1], p[2]))
    };
    let g: Vec<f64> = doc["gravity"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    let joints = doc["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            let j = j.as_table().unwrap();
            let m = j["mdh"].as_table().unwrap();
            let p = j["parameters"].as_table().unwrap();
            let chi: Vec<f64> = PARAM_NAMES.iter().map(|k| num(p, k).expect(k)).collect();
            Joint {
                name: j["name"].as_str().unwrap().to_string(),
                mdh: Mdh {
                    joint_type: JointType::from_sigma(m["sigma"].as_integer().unwrap() as u8).unwrap(),
                    alpha: angle(m, "alpha"),
                    d: num(m, "d").unwrap(),
                    theta_offset: angle(m, "theta_offset"),
                    r_offset: num(m, "r").unwrap(),
                },
                params: LinkParameters::from_array(&chi),
                limits: {
                    let l = j["limits"].as_table().unwrap();
                    let deg = |k: &str| num(l, k).map(f64::to_radians);
                    Limits {
                        q_min: deg("q_min_deg").or_else(|| num(l, "q_min")).unwrap(),
                        q_max: deg("q_max_deg").or_else(|| num(l, "q_max")).unwrap(),
                        qd_max: deg("qd_max_deg_s").or_else(|| num(l, "qd_max")).unwrap(),
                        qdd_max: deg("qdd_max_deg_s2").or_else(|| num(l, "qdd_max")).unwrap_or(f64::INFINITY),
                        tau_max: num(l, "tau_max").unwrap(),
                    }
                },
            }
        })
        .collect();
    Robot::new(doc["name"].as_str().unwrap(), joints, Vector3::new(g[0], g[1], g[2]), fixed("base"), fixed("tool"))
        .expect("default robot builds")
}

/// A copy of `robot` with every friction parameter and offset set to zero.
pub fn frictionless(robot: &Robot) -> Robot {
    let mut chi = robot.parameters();
    for j in 0..robot.dof() {
        for k in [1, 2, 3, 14, 15, 16] {
            chi[17 * j + k] = 0.0;
        }
    }
    robot.with_parameters(&chi).unwrap()
}

/// One revolute joint about the vertical axis (gravity does no work on it):
/// a point mass `m` at radius `r` on the x axis of frame 1, drive inertia `ia`,
/// friction fv, fc split evenly between motor and link.
pub fn single_joint(m: f64, r: f64, ia: f64, fv: f64, fc: f64) -> Robot {
    let mut chi = [0.0; 17];
    chi[0] = ia;
    chi[1] = fv / 2.0;
    chi[2] = fc / 2.0;
    chi[4] = 1e-6; // XX (a small positive tensor keeps the link consistent)
    chi[7] = m * r * r + 1e-6; // YY
    chi[9] = m * r * r + 1e-6; // ZZ
    chi[10] = m * r; // MX
    chi[13] = m;
    chi[14] = fv / 2.0;
    chi[15] = fc / 2.0;
    let joint = Joint {
        name: "J1".into(),
        mdh: Mdh { joint_type: JointType::Revolute, alpha: 0.0, d: 0.0, theta_offset: 0.0, r_offset: 0.0 },
        params: LinkParameters::from_array(&chi),
        limits: Limits { q_min: -10.0, q_max: 10.0, qd_max: 10.0, qdd_max: f64::INFINITY, tau_max: 1e3 },
    };
    Robot::new("one", vec![joint], Vector3::new(0.0, 0.0, -9.81), Matrix4::identity(), Matrix4::identity()).unwrap()
}
