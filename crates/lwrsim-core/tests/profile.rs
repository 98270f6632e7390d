//! The checked constructor of a wrench's time profile: the fields each kind takes,
//! and errors that name the field first.

use lwrsim_core::load::{Profile, ProfileFields, ProfileKind, PROFILE_FIELDS};
use lwrsim_core::Error;

fn message(kind: ProfileKind, fields: ProfileFields) -> String {
    match Profile::new(kind, fields) {
        Err(Error::Config(m)) => m,
        other => panic!("expected a Config error, got {other:?}"),
    }
}

#[test]
fn each_kind_names_its_fields() {
    assert_eq!(ProfileKind::Constant.fields(), &[] as &[&str]);
    assert_eq!(ProfileKind::Step.fields(), &["t_start"]);
    assert_eq!(ProfileKind::Ramp.fields(), &["t_start", "t_end"]);
    assert_eq!(ProfileKind::Table.fields(), &["times", "scale"]);
    for kind in [ProfileKind::Constant, ProfileKind::Step, ProfileKind::Ramp, ProfileKind::Table] {
        assert!(kind.fields().iter().all(|f| PROFILE_FIELDS.contains(f)));
    }
}

#[test]
fn valid_fields_make_the_profile() {
    let ramp = ProfileFields { t_start: Some(0.2), t_end: Some(0.6), ..Default::default() };
    assert_eq!(Profile::new(ProfileKind::Ramp, ramp.clone()).unwrap(), Profile::Ramp { t0: 0.2, t1: 0.6 });
    assert_eq!(Profile::new(ProfileKind::Ramp, ramp.clone()).unwrap().parts(), (ProfileKind::Ramp, ramp));
    assert_eq!(Profile::new(ProfileKind::Constant, ProfileFields::default()).unwrap(), Profile::Constant);
    let step = ProfileFields { t_start: Some(0.0), ..Default::default() };
    assert_eq!(Profile::new(ProfileKind::Step, step).unwrap(), Profile::Step { t0: 0.0 });
    let table = ProfileFields { times: Some(vec![0.0, 1.0]), scale: Some(vec![0.0, 2.0]), ..Default::default() };
    assert_eq!(
        Profile::new(ProfileKind::Table, table).unwrap(),
        Profile::Table { times: vec![0.0, 1.0], scale: vec![0.0, 2.0] }
    );
}

#[test]
fn errors_name_the_field_first() {
    let f = |t_start, t_end| ProfileFields { t_start, t_end, ..Default::default() };
    assert_eq!(message(ProfileKind::Ramp, f(Some(1.0), Some(0.5))), "t_end: must be after t_start (1 s), got 0.5 s");
    assert_eq!(message(ProfileKind::Ramp, f(Some(1.0), None)), "t_end: missing");
    assert_eq!(message(ProfileKind::Step, f(None, None)), "t_start: missing");
    assert_eq!(message(ProfileKind::Step, f(Some(f64::NAN), None)), "t_start: expected a finite number, got NaN");
    assert_eq!(message(ProfileKind::Step, f(Some(-1.0), None)), "t_start: must be >= 0, got -1");
    assert_eq!(message(ProfileKind::Step, f(Some(1.0), Some(2.0))), "t_end: not a field of the 'step' profile");
    assert_eq!(message(ProfileKind::Constant, f(Some(1.0), None)), "t_start: not a field of the 'constant' profile");
    let table = |times: Vec<f64>, scale: Vec<f64>| ProfileFields {
        times: Some(times),
        scale: Some(scale),
        ..Default::default()
    };
    assert!(message(ProfileKind::Table, table(vec![0.0, 2.0, 1.0], vec![0.0; 3]))
        .starts_with("times: must increase strictly"));
    for (times, scale) in [(vec![], vec![]), (vec![0.0, 1.0], vec![1.0]), (vec![0.0, f64::INFINITY], vec![1.0, 1.0])] {
        assert!(message(ProfileKind::Table, table(times, scale)).starts_with("times: a table profile needs"));
    }
    assert!(message(ProfileKind::Table, ProfileFields::default()).starts_with("times: a table profile needs"));
}
