//! Prints refray's Fresnel reflectance, exact and Schlick, as CSV over the incidence angle, for
//! the dielectrics and conductors of the validation scenes (`validation/fresnel_curves.py`
//! plots it against Mitsuba's own Fresnel functions).
//!
//! `cargo run --release --example fresnel_curves > fresnel.csv`
//! Columns: material, side (outside/inside for dielectrics), theta_deg, channel, exact, schlick.

use glam::Vec3;
use refray::fresnel::{
    fresnel_conductor, fresnel_dielectric, schlick_conductor, schlick_dielectric,
};

fn main() {
    let dielectrics = [("glass", 1.5f32), ("diamond", 2.417)];
    let conductors = [
        (
            "gold",
            Vec3::new(0.143119, 0.374957, 1.44248),
            Vec3::new(3.98316, 2.38572, 1.60322),
        ),
        (
            "aluminium",
            Vec3::new(1.65746, 0.880369, 0.521229),
            Vec3::new(9.22387, 6.26952, 4.837),
        ),
        (
            "chromium",
            Vec3::new(4.36968, 2.9167, 1.6547),
            Vec3::new(5.20643, 4.23136, 3.75495),
        ),
    ];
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
        for (name, eta, k) in conductors {
            let exact = fresnel_conductor(c, eta, k);
            let schlick = schlick_conductor(c, eta, k);
            for ch in 0..3 {
                println!(
                    "{name},outside,{theta:.3},{ch},{:.9},{:.9}",
                    exact[ch], schlick[ch]
                );
            }
        }
    }
}
