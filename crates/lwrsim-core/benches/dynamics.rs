//! Per-call cost of the model on the default 7-joint robot (kuka_lwr4).
//!
//! `cargo bench -p lwrsim-core --bench dynamics`. The robot is read from the
//! built-in robot file so the figures are for the shipped model; the states are
//! fixed random values inside the joint limits (the cost does not depend on them,
//! except Coulomb friction's sign, which is nonzero here).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use lwrsim_core::dynamics::{self, Data, Side};
use lwrsim_core::kinematics;
use lwrsim_core::robot::{transform, Joint, JointType, Limits, LinkParameters, Mdh, Robot, PARAM_NAMES};
use nalgebra::{Matrix4, Vector3};

const ROBOT_FILE: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/lwrsim/data/robots/kuka_lwr4.toml");

fn num(v: &toml::Value) -> f64 {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).expect("number")
}

fn vec3(v: &toml::Value) -> Vector3<f64> {
    let a = v.as_array().expect("array");
    Vector3::new(num(&a[0]), num(&a[1]), num(&a[2]))
}

/// Base/tool transform from `translation` and `bryant_deg` (the only form the
/// built-in file uses).
fn frame(t: &toml::Value) -> Matrix4<f64> {
    let b = vec3(&t["bryant_deg"]) * std::f64::consts::PI / 180.0;
    let r = kinematics::bryant_to_rotation(&[b.x, b.y, b.z]);
    transform(&r, &vec3(&t["translation"]))
}

/// The default robot, from its file (a minimal reader: the checks live in Python).
fn load_robot() -> Robot {
    let text = std::fs::read_to_string(ROBOT_FILE).expect("robot file");
    let doc: toml::Table = text.parse().expect("toml");
    let joints = doc["joints"]
        .as_array()
        .expect("joints")
        .iter()
        .map(|j| {
            let m = &j["mdh"];
            let deg = |k: &str, rad_key: &str| match m.get(k) {
                Some(v) => num(v).to_radians(),
                None => m.get(rad_key).map(num).unwrap_or(0.0),
            };
            let p = &j["parameters"];
            let chi: Vec<f64> = PARAM_NAMES.iter().map(|k| num(&p[*k])).collect();
            Joint {
                name: j["name"].as_str().expect("name").to_string(),
                mdh: Mdh {
                    joint_type: if num(&m["sigma"]) == 0.0 { JointType::Revolute } else { JointType::Prismatic },
                    alpha: deg("alpha_deg", "alpha"),
                    d: num(&m["d"]),
                    theta_offset: deg("theta_offset_deg", "theta_offset"),
                    r_offset: num(&m["r"]),
                },
                params: LinkParameters::from_array(&chi),
                limits: Limits::default(),
            }
        })
        .collect();
    Robot::new(doc["name"].as_str().unwrap(), joints, vec3(&doc["gravity"]), frame(&doc["base"]), frame(&doc["tool"]))
        .expect("robot")
}

fn bench(c: &mut Criterion) {
    let robot = load_robot();
    let n = robot.dof();
    let mut data = Data::new(&robot);
    let q = [0.31, -0.72, 1.05, 1.21, -0.44, 0.93, -1.6];
    let qd = [0.5, -1.1, 0.8, 0.3, -0.9, 1.7, -0.2];
    let qdd = [2.1, -0.4, 1.3, -3.0, 0.7, 2.5, -1.2];
    let tau = [10.0, -20.0, 5.0, 8.0, -1.0, 0.5, 0.3];
    let mut w = vec![0.0; n * dynamics::regressor_columns(&robot)];
    let mut jac = vec![0.0; 6 * n];

    let mut g = c.benchmark_group("kuka_lwr4");
    g.bench_function("idm", |b| {
        b.iter(|| {
            dynamics::idm(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&qdd), Side::Motor, None)[0]
        })
    });
    g.bench_function("inertia", |b| b.iter(|| dynamics::inertia(&robot, &mut data, black_box(&q))[(0, 0)]));
    g.bench_function("forward", |b| {
        b.iter(|| dynamics::forward(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&tau), None).unwrap()[0])
    });
    g.bench_function("regressor", |b| {
        b.iter(|| {
            dynamics::regressor(&robot, &mut data, black_box(&q), black_box(&qd), black_box(&qdd), Side::Motor, &mut w);
            w[0]
        })
    });
    g.bench_function("dgm", |b| b.iter(|| kinematics::dgm(&robot, &mut data, black_box(&q))));
    g.bench_function("jacobian", |b| {
        b.iter(|| {
            kinematics::jacobian(&robot, &mut data, black_box(&q), &mut jac);
            jac[0]
        })
    });
    // The floor under every call: one sin_cos per joint (std, i.e. the C library).
    g.bench_function("sin_cos_x7", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for x in black_box(&q) {
                let (s, c) = x.sin_cos();
                acc += s * c;
            }
            acc
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
