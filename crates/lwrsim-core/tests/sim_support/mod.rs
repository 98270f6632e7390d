//! Robots for the trajectory, control, plant and closed-loop tests: the built-in
//! KUKA LWR 4 file, read with a minimal TOML reader, and a one-joint arm.
#![allow(dead_code)]

use lwrsim_core::robot::{Joint, JointType, Limits, LinkParameters, Mdh, Robot, PARAM_NAMES};
use nalgebra::{Matrix4, Vector3};

fn num(v: &toml::Value) -> f64 {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).expect("number")
}

/// The default KUKA LWR 4 (python/lwrsim/data/robots/kuka_lwr4.toml; base and tool identity there).
pub fn lwr() -> Robot {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/lwrsim/data/robots/kuka_lwr4.toml");
    let doc: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    let deg = std::f64::consts::PI / 180.0;
    let joints = doc["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            let mdh = &j["mdh"];
            let p = &j["parameters"];
            let l = &j["limits"];
            let chi: Vec<f64> = PARAM_NAMES.iter().map(|k| num(&p[*k])).collect();
            let get = |k: &str| l.get(k).map(num);
            Joint {
                name: j["name"].as_str().unwrap().into(),
                mdh: Mdh {
                    joint_type: JointType::from_sigma(mdh["sigma"].as_integer().unwrap() as u8).unwrap(),
                    alpha: num(&mdh["alpha_deg"]) * deg,
                    d: num(&mdh["d"]),
                    theta_offset: num(&mdh["theta_offset"]),
                    r_offset: num(&mdh["r"]),
                },
                params: LinkParameters::from_array(&chi),
                limits: Limits {
                    q_min: get("q_min_deg").unwrap() * deg,
                    q_max: get("q_max_deg").unwrap() * deg,
                    qd_max: get("qd_max_deg_s").unwrap() * deg,
                    qdd_max: get("qdd_max_deg_s2").map(|x| x * deg).unwrap_or(f64::INFINITY),
                    tau_max: get("tau_max").unwrap(),
                },
            }
        })
        .collect();
    Robot::new("kuka_lwr4", joints, Vector3::new(0.0, 0.0, -9.81), Matrix4::identity(), Matrix4::identity()).unwrap()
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
