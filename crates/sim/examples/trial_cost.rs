//! Prints the cost of one 5 s trial of the rig twin at the default settings.
use actuation::Actuation;
use dynamics::{Elasticity, MassModel, Model, SegmentModel};
use kinematics::{OutputMap, Parametrization, Segment};
use nalgebra::{DMatrix, DVector, Vector3};
use sim::{InputMap, PlantDifferences, SimSettings, Twin};

fn main() {
    for p in [
        Parametrization::DeltaPcc { d_delta: 1.0 },
        Parametrization::Pcc,
    ] {
        let e = Elasticity {
            kappa: 10.0,
            kappa_phi: 10.0,
            kappa_dl: 1000.0,
            d: 5.0,
            d_phi: 5.0,
            d_dl: 10.0,
        };
        let seg = SegmentModel {
            segment: Segment::new(p, 0.3),
            mass_model: MassModel::Distributed,
            mass: 0.25,
            inertia: Vector3::new(5e-3, 5e-3, 0.0),
            elasticity: e,
        };
        let a = DMatrix::from_fn(6, 3, |r, c| if r % 3 == c { 1.0 } else { 0.0 });
        let model = Model::new(
            vec![seg.clone(), seg],
            vec![],
            Vector3::new(0.0, 0.0, -9.81),
            Some(Actuation::Direct(a)),
            8,
        )
        .expect("valid");
        let twin = Twin {
            model,
            output: OutputMap::Sum,
            inputs: InputMap::Direct,
            differences: PlantDifferences::default(),
            settings: SimSettings::default(),
            initial_q: vec![0.0, 0.01, 0.0, 0.0, 0.01, 0.0],
        };
        let input: Vec<DVector<f64>> = (0..501)
            .map(|k| {
                DVector::from_vec(vec![
                    0.2 * (k as f64 * 0.01).sin(),
                    2.0 * (k as f64 / 500.0),
                    -1.0,
                ])
            })
            .collect();
        let start = std::time::Instant::now();
        let r = twin.run_trial(0, &input, None);
        println!("{p:?}: {:?} in {:?}", r.map(|r| r.stats), start.elapsed());
    }
}
