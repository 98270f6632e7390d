//! The core's one error type: each kind of mistake is its variant, and the text a
//! user reads is the message the old per-module errors had.

mod common;

use lwrsim_core::cartesian::{CartesianReference, CartesianTrajectory, OrientationMode};
use lwrsim_core::control::{ComputedTorque, FrictionCompensation, Pid};
use lwrsim_core::dynamics::{self, Data};
use lwrsim_core::igm::IgmOptions;
use lwrsim_core::plant::{AnalyticPlant, Integrator};
use lwrsim_core::sim::{self, SimConfig};
use lwrsim_core::trajectory::JointTrajectory;
use lwrsim_core::{Error, Robot};
use nalgebra::{Matrix4, Vector3};

#[test]
fn each_kind_is_its_variant_with_the_same_text() {
    let e = Robot::new("x", vec![], Vector3::zeros(), Matrix4::identity(), Matrix4::identity()).unwrap_err();
    assert!(matches!(e, Error::Model(_)));
    assert_eq!(e.to_string(), "a robot needs at least one joint");

    let e = JointTrajectory::new(&[0.0, 0.0], 2, &[1.0; 2], &[1.0; 2], 0.0).unwrap_err();
    assert!(matches!(e, Error::Trajectory(_)));
    assert_eq!(e.to_string(), "points must have at least 2 rows (start and end), got 1");

    let e = FrictionCompensation::parse("sign").unwrap_err();
    assert!(matches!(e, Error::Control(_)));
    assert_eq!(e.to_string(), "friction must be \"model\", \"desired\" or \"none\", got \"sign\"");

    let e = Integrator::parse("euler").unwrap_err();
    assert!(matches!(e, Error::Plant(_)));
    assert_eq!(e.to_string(), "integrator must be \"time_stepping\" or \"rk4\", got \"euler\"");

    let e = IgmOptions { max_iter: 0, ..IgmOptions::default() }.check().unwrap_err();
    assert!(matches!(e, Error::Config(_)));
    assert_eq!(e.to_string(), "max_iter must be at least 1");
}

#[test]
fn structured_kinds_keep_their_data() {
    let robot = common::lwr4_with_tool(0.0);
    // The IGM's failure, with where it was asked before the message.
    let start = [0.4, 0.0, 0.5, 0.0, 0.0, 0.0];
    let traj =
        CartesianTrajectory::new(&[[2.0; 6], start], &[1.0; 6], &[1.0; 6], 0.0, OrientationMode::Bryant).unwrap();
    match CartesianReference::new(&robot, traj, &[0.0; 7], IgmOptions::default()).unwrap_err() {
        Error::Igm(e) => {
            assert_eq!(e.reason(), "out of reach");
            assert_eq!(e.target, [2.0; 6]);
            assert!(
                e.to_string()
                    .starts_with("pose 0 of the Cartesian trajectory refused: IGM failed for pose p = [2.000000, "),
                "{e}"
            );
        }
        other => panic!("not an IGM error: {other:?}"),
    }
    // A non-physical parameter set: the forward dynamics' own variant.
    let bad = common::non_physical(&robot);
    let mut data = Data::new(&bad);
    let e = dynamics::forward(&bad, &mut data, &[0.0; 7], &[0.0; 7], &[0.0; 7], None).unwrap_err();
    assert!(matches!(e, Error::SingularInertia));
    assert_eq!(e.to_string(), "the inertia matrix A(q) is not positive definite (non-physical parameters?)");
    // A limit keeps its field; a run refused before the loop is a Config error.
    let e = lwrsim_core::limits::sample_count(1e300, 1e-3, 7).map_err(Error::from).unwrap_err();
    assert!(matches!(&e, Error::Limit(l) if l.field == "timing.duration"), "{e}");
    let mut plant = AnalyticPlant::new(robot.clone(), Integrator::TimeStepping, 1, 1e-3).unwrap();
    let mut hold = JointTrajectory::new(&[0.0; 14], 7, &[1.0; 7], &[1.0; 7], 0.0).unwrap();
    let mut ctc = ComputedTorque::new(robot, &[1.0; 7], &[1.0; 7], FrictionCompensation::Model).unwrap();
    let cfg = SimConfig::new(0.0, 1.0, vec![1.0; 7], vec![1.0; 7]);
    let Err(e) = sim::simulate(&mut hold, &mut ctc, &mut plant, &cfg) else { panic!("ts = 0 ran") };
    assert!(matches!(e, Error::Config(_)));
    assert_eq!(e.to_string(), "ts must be finite and > 0 s, got 0");
    // A run that stops (an arm falling under gravity, a small speed bound): time, joint and log survive.
    let mut pid = Pid::new(&[0.0; 7], &[0.0; 7], &[0.0; 7], 50.0, None, None).unwrap();
    let mut cfg = SimConfig::new(1e-3, 1.0, vec![1.0; 7], vec![1e-3; 7]);
    cfg.q0 = Some(vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let Err(e) = sim::simulate(&mut hold, &mut pid, &mut plant, &cfg) else { panic!("the arm did not fall") };
    match e {
        Error::Simulation(s) => {
            assert!(s.time > 0.0 && s.joint.is_some() && s.log.len > 0);
            assert!(s.to_string().starts_with(&format!("at t = {:.6} s, joint ", s.time)), "{s}");
        }
        other => panic!("not a stopped run: {other:?}"),
    }
}
