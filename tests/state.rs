//! `Simulator::save_state` / `load_state`: a state read back into a fresh
//! simulator of the same scenario steps on to exactly the same state, word
//! for word, for every built-in scenario and controller and for the soil
//! models, sensor and actuator dynamics whose internals carry over; a state
//! that does not fit is refused and changes nothing.

use excav::{ControllerKind, Scenario, Simulator};

/// A shortened dig of built-in `name` under `controller`, with `sets`.
fn scenario(name: &str, controller: ControllerKind, sets: &[(&str, &str)]) -> Scenario {
    let mut sc = Scenario::builtin(name).unwrap();
    sc.controller = controller;
    if sc.path.kind == excav::PathKind::Trench {
        sc.set("path.duration", "4").unwrap();
    } else {
        // A waypoint path is shortened by its time scale (56 s to 5.6 s).
        sc.set("path.time_scale", "0.1").unwrap();
    }
    sc.set("path.hold", "1").unwrap();
    for (k, v) in sets {
        sc.set(k, v).unwrap();
    }
    sc
}

/// The states after each of `n` more steps.
fn ahead(sim: &mut Simulator, n: usize) -> Vec<Vec<u64>> {
    (0..n)
        .map(|_| {
            sim.step().unwrap();
            sim.save_state()
        })
        .collect()
}

fn check(sc: &Scenario) {
    let mut sim = sc.build().unwrap();
    for _ in 0..1500 {
        sim.step().unwrap();
    }
    let saved = sim.save_state();
    let original = ahead(&mut sim, 600);
    let mut other = sc.build().unwrap();
    other.load_state(&saved).unwrap();
    assert_eq!(other.save_state(), saved);
    assert_eq!(other.step_index(), 1500);
    assert_eq!(ahead(&mut other, 600), original, "{}", sc.to_text());
    assert_eq!(
        other.metrics().values().map(f64::to_bits),
        sim.metrics().values().map(f64::to_bits)
    );
}

#[test]
fn every_builtin_and_controller_steps_on_to_the_same_words() {
    use ControllerKind::*;
    for (name, _) in excav::scenario::BUILTINS {
        for controller in [Pd, Compliance, Adaptive] {
            check(&scenario(name, controller, &[]));
        }
    }
}

#[test]
fn soil_models_sensors_and_actuators_carry_over() {
    use ControllerKind::*;
    check(&scenario("paper-moving", Pd, &[("soil.model", "fee")]));
    check(&scenario(
        "paper-moving",
        Pd,
        &[
            ("sensor.noise_std_x", "2"),
            ("sensor.bandwidth_hz", "30"),
            ("sensor.rate_hz", "250"),
            ("arm.motor_tau", "0.01"),
            ("arm.viscous_friction", "1, 1, 0.1"),
        ],
    ));
    check(&scenario(
        "paper-moving",
        Compliance,
        &[("soil.field.std", "0.3"), ("soil.carve", "true")],
    ));
}

#[test]
fn a_state_that_does_not_fit_is_refused_and_changes_nothing() {
    let pd = scenario("paper-moving", ControllerKind::Pd, &[]);
    let comp = scenario("paper-moving", ControllerKind::Compliance, &[]);
    let mut sim = pd.build().unwrap();
    for _ in 0..10 {
        sim.step().unwrap();
    }
    let words = sim.save_state();
    let mut fresh = pd.build().unwrap();
    let before = fresh.save_state();
    let mut longer = words.clone();
    longer.push(0);
    let mut other_magic = words.clone();
    other_magic[0] ^= 1;
    let compliance_state = comp.build().unwrap().save_state();
    for bad in [
        &words[..words.len() - 1],
        &longer[..],
        &other_magic[..],
        &[][..],
        &compliance_state[..],
    ] {
        let e = fresh.load_state(bad).unwrap_err();
        assert!(e.to_string().contains("state"), "{e}");
        assert_eq!(fresh.save_state(), before);
    }
}
