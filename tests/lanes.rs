//! The lockstep plant (one dig per SIMD lane) against the scalar dig: W
//! random arms, soils and states stepped together by the generic RK4
//! substep must give, lane by lane, the bits of the scalar substep on each
//! dig alone — with the scalar side reading the full `RatchetSoil` (the
//! simulator's own soil) and the lanes the per-lane `FlatSoil`, at every
//! width and on every instruction set this CPU runs. A real check: any
//! difference in an operation, its order, a selection or a fallback
//! (fast joints take the direct trig, lanes out of soil get no force)
//! changes bits within a few substeps of a chaotic arm.

mod common;

use common::SplitMix64;
use excav::arm::{Arm, ArmCoeffs, ArmParams, Trig};
use excav::lanes::{Isa, LaneKernel, Lanes, Mask, Real, dispatch};
use excav::sim::{HeldTorque, PlantPoint, plant_substep};
use excav::soil::{FlatSoil, RatchetSoil, SoilParams};
use nalgebra::Vector2;

/// One dig's plant: its arm, soil, held torque and state [θ; θ̇].
#[derive(Clone)]
struct Dig {
    arm: Arm,
    soil: RatchetSoil,
    tau: [f64; 3],
    x: [f64; 6],
}

fn digs(n: usize, seed: u64) -> Vec<Dig> {
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|i| {
            // Table 2's arm, every parameter × uniform(0.7, 1.3).
            let mut ap = ArmParams::default();
            for v in ap
                .link_mass
                .iter_mut()
                .chain(&mut ap.link_length)
                .chain(&mut ap.joint_mass)
                .chain(std::iter::once(&mut ap.gravity))
            {
                *v *= rng.range(0.7, 1.3);
            }
            let arm = Arm::try_new(ap).unwrap();
            let q = [
                1.1 + rng.range(-0.3, 0.3),
                -2.09 + rng.range(-0.3, 0.3),
                -0.57 + rng.range(-0.3, 0.3),
            ];
            // Every third dig fast enough for the stages' direct trig.
            let fast = if i % 3 == 2 { 20.0 } else { 0.5 };
            let qd = [0, 1, 2].map(|_| rng.range(-fast, fast));
            let tip = arm.tip(&q.into());
            let mut p = SoilParams::paper_moving();
            for v in p.k.iter_mut().chain(&mut p.b).chain(&mut p.m) {
                *v *= rng.range(0.5, 1.5);
            }
            // Ground above the tip (in soil, carrying soil) for most digs, below
            // for some (no force, no carried mass).
            p.ground_y = tip[1] + if i % 5 == 3 { -0.05 } else { 0.05 };
            let env = tip + Vector2::new(rng.range(-0.03, 0.03), rng.range(-0.03, 0.03));
            let soil = RatchetSoil::try_new(p, &env).unwrap();
            let tau = [0, 1, 2].map(|_| rng.range(-40.0, 40.0));
            Dig {
                arm,
                soil,
                tau,
                x: [q[0], q[1], q[2], qd[0], qd[1], qd[2]],
            }
        })
        .collect()
}

const SUBSTEPS: usize = 400;
const H: f64 = 2.5e-4;

/// The scalar dig: the generic substep at `f64` on the simulator's own soil.
fn scalar_run(d: &Dig) -> Vec<u64> {
    let mut x = d.x;
    let mut out = Vec::new();
    for s in 0..SUBSTEPS {
        let trig = Trig::of(&[x[0], x[1], x[2]]);
        let p = PlantPoint::at_state(d.arm.coeffs(), &d.soil, trig, &[x[3], x[4], x[5]]);
        let (fc, _, ok) = p.measured_force(&d.tau);
        out.extend(fc.map(|v| if ok { v.to_bits() } else { 0 }));
        plant_substep(
            d.arm.coeffs(),
            &d.soil,
            &HeldTorque(d.tau),
            &p,
            s as f64 * H,
            H,
            &mut x,
        );
        out.extend(x.map(f64::to_bits));
    }
    out
}

/// The same digs W at a time, lane i of each batch one dig.
struct Batch<'a>(&'a [Dig]);

impl LaneKernel for Batch<'_> {
    type Output = Vec<Vec<u64>>;
    fn run<const W: usize>(self) -> Vec<Vec<u64>> {
        let mut all = Vec::new();
        for chunk in self.0.chunks(W) {
            let d = |i: usize| &chunk[i.min(chunk.len() - 1)];
            let arm = ArmCoeffs::<Lanes<W>>::from_fn(|i| *d(i).arm.coeffs());
            let soil = FlatSoil::<Lanes<W>>::from_fn(|i| d(i).soil.clone());
            let tau = HeldTorque(std::array::from_fn(|k| Lanes::from_fn(|i| d(i).tau[k])));
            let mut x: [Lanes<W>; 6] = std::array::from_fn(|k| Lanes::from_fn(|i| d(i).x[k]));
            let mut out = vec![Vec::new(); chunk.len()];
            for s in 0..SUBSTEPS {
                let trig = Trig::of(&[x[0], x[1], x[2]]);
                let p = PlantPoint::at_state(&arm, &soil, trig, &[x[3], x[4], x[5]]);
                let (fc, _, ok) = p.measured_force(&tau.0);
                let t = Lanes::splat(s as f64 * H);
                plant_substep(&arm, &soil, &tau, &p, t, Lanes::splat(H), &mut x);
                for (i, o) in out.iter_mut().enumerate() {
                    o.extend(fc.map(|v| if ok.lane(i) { v.lane(i).to_bits() } else { 0 }));
                    o.extend(x.map(|v| v.lane(i).to_bits()));
                }
            }
            all.extend(out);
        }
        all
    }
}

/// Open-loop digs in stiff soil that stay finite over the run (a NaN, whose
/// payload is not part of IEEE's contract, would hide a difference).
fn finite_digs() -> Vec<Dig> {
    let finite = |w: &Vec<u64>| w.iter().all(|b| f64::from_bits(*b).is_finite());
    digs(40, 41)
        .into_iter()
        .filter(|d| finite(&scalar_run(d)))
        .collect()
}

#[test]
fn every_lane_is_the_scalar_dig_to_the_bit() {
    let digs = finite_digs();
    assert!(digs.len() >= 20, "{} finite digs", digs.len());
    for d in &digs {
        assert!(d.soil.is_flat_homogeneous());
    }
    let want: Vec<Vec<u64>> = digs.iter().map(scalar_run).collect();
    // The digs really differ; some in soil, some out, some fast.
    assert!(want.windows(2).all(|w| w[0] != w[1]));
    for isa in Isa::ALL {
        for (w, got) in [
            (1, dispatch::<1, _>(isa, Batch(&digs))),
            (2, dispatch::<2, _>(isa, Batch(&digs))),
            (4, dispatch::<4, _>(isa, Batch(&digs))),
            (8, dispatch::<8, _>(isa, Batch(&digs))),
        ] {
            for (i, (g, e)) in got.iter().zip(&want).enumerate() {
                let first = g.iter().zip(e).position(|(a, b)| a != b);
                assert!(
                    first.is_none(),
                    "{isa:?} x{w}: dig {i} differs at value {first:?}"
                );
            }
        }
    }
}

#[test]
fn a_fast_lane_takes_the_direct_trig_without_touching_its_neighbours() {
    // The same slow dig in three lanes, a fast one (whose last RK4 stages
    // take the direct trig) in the fourth: every lane keeps its own dig's bits.
    let all = finite_digs();
    let d = all[0].clone();
    let fast = all.iter().find(|f| f.x[3].abs() > 5.0).unwrap().clone();
    let set = [d.clone(), fast.clone(), d.clone(), d.clone()];
    let got = dispatch::<4, _>(Isa::detect(), Batch(&set));
    assert_eq!(got[0], scalar_run(&d));
    assert_eq!(got[1], scalar_run(&fast));
    assert_eq!(got[2], got[0]);
    assert_ne!(got[0], got[1]);
}
