//! A steady forward-dynamics loop on the 2PCC robot, for profilers:
//! `cargo build --release -p softilc-benches --example profile_fd` then
//! `perf record -g target/release/examples/profile_fd`.

use dynamics::{Data, forward_dynamics};

fn main() {
    let r = &softilc_benches::robots()[0];
    let model = &r.robot.model;
    let mut data = Data::<f64>::new(model);
    let mut checksum = 0.0;
    for _ in 0..200_000 {
        checksum += forward_dynamics(model, &mut data, &r.q, &r.qdot, &r.u, None)
            .expect("regular state")[0];
    }
    println!("{checksum}");
}
