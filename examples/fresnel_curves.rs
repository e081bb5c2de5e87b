//! Prints refray's Fresnel reflectance, exact and Schlick, as CSV over the incidence angle, for
//! the dielectrics and conductors of the validation scenes (the metals of `conventions.json`;
//! `validation/fresnel_curves.py` plots it against Mitsuba's own Fresnel functions).
//!
//! `cargo run --release --example fresnel_curves > fresnel.csv`
//! Columns: material, side (outside/inside for dielectrics), theta_deg, channel, exact, schlick.

use refray::fresnel::{
    fresnel_conductor, fresnel_dielectric, schlick_conductor, schlick_dielectric,
};

fn main() {
    let dielectrics = [("glass", 1.5f32), ("diamond", 2.417)];
    let conductors = refray::conventions::get().conductors.all();
    println!("material,side,theta_deg,channel,exact,schlick");
    // 0.05° steps, plus the last degree before grazing in 0.005° steps.
    let angles = (0..1780)
        .map(|i| i as f64 * 0.05)
        .chain((0..200).map(|i| 89.0 + i as f64 * 0.005));
    for theta in angles {
        let c = theta.to_radians().cos() as f32;
        for (name, eta) in dielectrics {
            for (side, cos) in [("outside", c), ("inside", -c)] {
                let exact = fresnel_dielectric(cos, eta).f;
                let schlick = schlick_dielectric(cos, eta);
                println!("{name},{side},{theta:.3},0,{exact:.9},{schlick:.9}");
            }
        }
        for (name, metal) in conductors {
            let exact = fresnel_conductor(c, metal.eta(), metal.k());
            let schlick = schlick_conductor(c, metal.eta(), metal.k());
            for ch in 0..3 {
                println!(
                    "{name},outside,{theta:.3},{ch},{:.9},{:.9}",
                    exact[ch], schlick[ch]
                );
            }
        }
    }
}
