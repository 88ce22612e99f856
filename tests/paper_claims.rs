//! The paper's claims as regression tests with tolerances (docs/conventions.md, the
//! paper's Figs. 9–18): each bound is the paper's statement or the issue's
//! bar, not a copy of our own output.

use excav::paper::{CASES, Case, claims, run_case, stiffness_study};

fn cases() -> Vec<Case> {
    CASES
        .iter()
        .map(|&(s, c)| run_case(s, c, &[], 1000, &mut ()).unwrap())
        .collect()
}

#[test]
fn every_claim_of_the_paper_holds() {
    let cases = cases();
    let study = stiffness_study(&[]).unwrap();
    let cl = claims(&cases, &study);
    assert_eq!(cl.len(), 8);
    for c in &cl {
        assert!(c.met, "{}: ours {} (bar {})", c.claim, c.ours, c.bar);
    }
    let get = |s: &str, c: &str| {
        cases
            .iter()
            .find(|x| x.scenario == s && x.controller.name() == c)
            .unwrap()
            .metrics
    };
    // Moving, PD: about 2.5 cm (paper), with a sawtooth of several ~100 N failures.
    let mp = get("paper-moving", "pd");
    assert!((0.015..=0.035).contains(&mp.max_depth_err));
    assert!((4..=10).contains(&mp.failures));
    assert!((70.0..=140.0).contains(&mp.peak_force_x));
    // Moving, compliance: below 1 cm, and does not quite reach the end (paper's future work).
    let mc = get("paper-moving", "compliance");
    assert!(mc.max_depth_err < 0.01);
    assert!(mc.final_x_err > 0.02);
    // Fixed: PD ends > 20 cm short and digs worse than compliance.
    let fp = get("paper-fixed", "pd");
    let fc = get("paper-fixed", "compliance");
    assert!(fp.final_x_err > 0.20);
    assert!(fp.max_depth_err > 2.0 * fc.max_depth_err);
    // Adaptive: no worse than nonlinear compliance on depth in the moving case.
    let ma = get("paper-moving", "adaptive");
    assert!(ma.max_depth_err <= mc.max_depth_err);
}
