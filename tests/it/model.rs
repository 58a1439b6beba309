//! The quadrotor of eq. 3 and the rotor mixing of eq. 2, checked against physics that can be
//! worked out by hand (Table 2's parameters, z pointing down).

use nalgebra::{Matrix3, Rotation3, Vector3};
use quadtune::model::integrator::rk4_step;
use quadtune::model::{
    derivative, euler_rates, idx, position_rates, rotation, rotor_mixing, rotor_speeds_limited,
    rotor_speeds_squared, Actuation, Plant, Trig, Vehicle, Wind, N_STATES,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn plant() -> (Vehicle, Plant<f64>) {
    let v = Vehicle::default();
    (v, Plant::new(&v, &Wind::default()))
}

fn hover(v: &Vehicle) -> Actuation<f64> {
    Actuation {
        thrust: v.mass * v.gravity,
        torque: [0.0; 3],
    }
}

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(0x5eed_0002)
}

fn mat(r: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| r[i][j])
}

fn random_angles(rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    use std::f64::consts::PI;
    (
        rng.random_range(-PI..PI),
        // Stay away from theta = +-pi/2, where eq. 3's Euler kinematics is singular.
        rng.random_range(-1.4..1.4),
        rng.random_range(-3.0 * PI..3.0 * PI),
    )
}

#[test]
fn table2_is_the_default_vehicle() {
    let v = Vehicle::default();
    assert_eq!(v.ix, 8.5532e-3);
    assert_eq!(v.iy, 8.5532e-3);
    assert_eq!(v.iz, 1.476e-2);
    assert_eq!(v.gravity, 9.81);
    assert_eq!(v.mass, 0.964);
    assert_eq!(v.thrust_coeff, 7.66e-5);
    assert_eq!(v.drag_coeff, 5.63e-6);
    assert_eq!(v.arm_length, 0.22);
    assert!((v.hover_thrust() - 0.964 * 9.81).abs() < 1e-12);
}

#[test]
fn hover_equilibrium_has_zero_derivative() {
    let (v, p) = plant();
    let mut rng = rng();
    for _ in 0..20 {
        // Any position and any yaw: level, at rest, f_t = m g.
        let mut s = [0.0; N_STATES];
        s[idx::X] = rng.random_range(-10.0..10.0);
        s[idx::Y] = rng.random_range(-10.0..10.0);
        s[idx::Z] = rng.random_range(-10.0..10.0);
        s[idx::PSI] = rng.random_range(-7.0..7.0);
        let d = derivative(&p, &s, &hover(&v));
        for (i, di) in d.iter().enumerate() {
            assert!(di.abs() < 1e-12, "state {i}: derivative {di} at hover");
        }
    }
}

#[test]
fn open_loop_hover_stays_put() {
    let (v, p) = plant();
    let a = hover(&v);
    let mut s = [0.0; N_STATES];
    s[idx::Z] = -2.0; // 2 m up (z down)
    s[idx::PSI] = 0.3;
    let start = s;
    let dt = 1e-3;
    for k in 0..10_000 {
        s = rk4_step(
            &mut |_: f64, x: &[f64; 12]| derivative(&p, x, &a),
            k as f64 * dt,
            &s,
            dt,
        );
    }
    for i in 0..N_STATES {
        assert!(
            (s[i] - start[i]).abs() < 1e-9,
            "state {i} drifted from {} to {} in 10 s of hover",
            start[i],
            s[i]
        );
    }
}

#[test]
fn free_fall_accelerates_at_g_downwards() {
    let (v, p) = plant();
    let a = Actuation {
        thrust: 0.0,
        torque: [0.0; 3],
    };
    let s = [0.0; N_STATES];
    let d = derivative(&p, &s, &a);
    // z points down: w' = +g, everything else at rest.
    assert!((d[idx::W] - v.gravity).abs() < 1e-12, "w' = {}", d[idx::W]);
    for (i, di) in d.iter().enumerate() {
        if i != idx::W {
            assert_eq!(*di, 0.0, "state {i}");
        }
    }
    // Integrated: z = g t^2 / 2, w = g t (RK4 is exact on this polynomial motion).
    let dt = 1e-3;
    let mut x = s;
    for k in 0..2000 {
        x = rk4_step(
            &mut |_: f64, y: &[f64; 12]| derivative(&p, y, &a),
            k as f64 * dt,
            &x,
            dt,
        );
    }
    let t: f64 = 2.0;
    assert!(
        (x[idx::Z] - 0.5 * v.gravity * t * t).abs() < 1e-9,
        "z = {}",
        x[idx::Z]
    );
    assert!(
        (x[idx::W] - v.gravity * t).abs() < 1e-9,
        "w = {}",
        x[idx::W]
    );
    assert!(x[idx::X].abs() < 1e-15 && x[idx::Y].abs() < 1e-15);
}

#[test]
fn thrust_above_hover_climbs() {
    // f_t acts along -z_body: twice the hover thrust gives w' = -g (up at g).
    let (v, p) = plant();
    let a = Actuation {
        thrust: 2.0 * v.mass * v.gravity,
        torque: [0.0; 3],
    };
    let d = derivative(&p, &[0.0; N_STATES], &a);
    assert!((d[idx::W] + v.gravity).abs() < 1e-12, "w' = {}", d[idx::W]);
}

#[test]
fn pure_torque_about_each_axis_gives_tau_over_i() {
    let (v, p) = plant();
    let inertia = [v.ix, v.iy, v.iz];
    let rate = [idx::P, idx::Q, idx::R];
    for axis in 0..3 {
        for tau in [0.01, -0.2, 1.5] {
            let mut a = hover(&v);
            a.torque[axis] = tau;
            let d = derivative(&p, &[0.0; N_STATES], &a);
            let want = tau / inertia[axis];
            assert!(
                (d[rate[axis]] - want).abs() < 1e-12 * want.abs().max(1.0),
                "axis {axis}: {} vs tau/I = {want}",
                d[rate[axis]]
            );
            for (i, di) in d.iter().enumerate() {
                if i != rate[axis] {
                    assert!(di.abs() < 1e-12, "axis {axis}: state {i} moved ({di})");
                }
            }
        }
    }
}

#[test]
fn wind_force_and_torque_enter_as_f_over_m_and_tau_over_i() {
    let v = Vehicle::default();
    let w = Wind {
        force: [0.3, -0.2, 0.5],
        torque: [0.01, 0.02, -0.03],
    };
    let p: Plant<f64> = Plant::new(&v, &w);
    let d = derivative(&p, &[0.0; N_STATES], &hover(&v));
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(d[idx::U], 0.3 / v.mass));
    assert!(close(d[idx::V], -0.2 / v.mass));
    assert!(close(d[idx::W], 0.5 / v.mass));
    assert!(close(d[idx::P], 0.01 / v.ix));
    assert!(close(d[idx::Q], 0.02 / v.iy));
    assert!(close(d[idx::R], -0.03 / v.iz));
}

#[test]
fn rotation_matrix_is_orthonormal_with_det_one() {
    let mut rng = rng();
    for _ in 0..1000 {
        let (phi, theta, psi) = random_angles(&mut rng);
        let r = mat(rotation(&Trig::of(phi, theta, psi)));
        let err = (r.transpose() * r - Matrix3::identity()).abs().max();
        assert!(err < 1e-14, "R^T R - I = {err} at {phi} {theta} {psi}");
        assert!(
            (r.determinant() - 1.0).abs() < 1e-14,
            "det {}",
            r.determinant()
        );
    }
}

#[test]
fn rotation_matrix_is_zyx_euler_body_to_inertial() {
    // Eq. 3's first block is R = Rz(psi) Ry(theta) Rx(phi); nalgebra builds the same product
    // independently.
    let mut rng = rng();
    for _ in 0..1000 {
        let (phi, theta, psi) = random_angles(&mut rng);
        let ours = mat(rotation(&Trig::of(phi, theta, psi)));
        let theirs = Rotation3::from_euler_angles(phi, theta, psi).into_inner();
        assert!(
            (ours - theirs).abs().max() < 1e-13,
            "at {phi} {theta} {psi}: {ours} vs {theirs}"
        );
    }
}

#[test]
fn position_rates_rotate_body_velocity() {
    let mut rng = rng();
    for _ in 0..200 {
        let (phi, theta, psi) = random_angles(&mut rng);
        let mut s = [0.0; N_STATES];
        s[idx::U] = rng.random_range(-5.0..5.0);
        s[idx::V] = rng.random_range(-5.0..5.0);
        s[idx::W] = rng.random_range(-5.0..5.0);
        let got = Vector3::from(position_rates(&s, &Trig::of(phi, theta, psi)));
        let want = Rotation3::from_euler_angles(phi, theta, psi)
            * Vector3::new(s[idx::U], s[idx::V], s[idx::W]);
        assert!((got - want).norm() < 1e-12);
        // A rotation keeps the speed.
        assert!((got.norm() - want.norm()).abs() < 1e-12);
    }
}

#[test]
fn euler_kinematics_is_identity_at_zero_angles() {
    let mut rng = rng();
    let t = Trig::of(0.0, 0.0, 0.0);
    for _ in 0..100 {
        let mut s = [0.0; N_STATES];
        s[idx::P] = rng.random_range(-10.0..10.0);
        s[idx::Q] = rng.random_range(-10.0..10.0);
        s[idx::R] = rng.random_range(-10.0..10.0);
        let e = euler_rates(&s, &t);
        assert_eq!(e, [s[idx::P], s[idx::Q], s[idx::R]]);
    }
}

#[test]
fn euler_kinematics_inverts_the_body_rate_map() {
    // Body rates from Euler-angle rates (ZYX): p = phi' - s(theta) psi',
    // q = c(phi) theta' + s(phi) c(theta) psi', r = -s(phi) theta' + c(phi) c(theta) psi'.
    let mut rng = rng();
    for _ in 0..500 {
        let (phi, theta, psi) = random_angles(&mut rng);
        let mut s = [0.0; N_STATES];
        s[idx::P] = rng.random_range(-3.0..3.0);
        s[idx::Q] = rng.random_range(-3.0..3.0);
        s[idx::R] = rng.random_range(-3.0..3.0);
        let [dphi, dth, dpsi] = euler_rates(&s, &Trig::of(phi, theta, psi));
        let (sp, cp, st, ct) = (phi.sin(), phi.cos(), theta.sin(), theta.cos());
        let p = dphi - st * dpsi;
        let q = cp * dth + sp * ct * dpsi;
        let r = -sp * dth + cp * ct * dpsi;
        let tol = 1e-9 / ct.abs();
        assert!((p - s[idx::P]).abs() < tol, "p {p} vs {}", s[idx::P]);
        assert!((q - s[idx::Q]).abs() < tol, "q {q} vs {}", s[idx::Q]);
        assert!((r - s[idx::R]).abs() < tol, "r {r} vs {}", s[idx::R]);
    }
}

#[test]
fn gyroscopic_terms_vanish_for_rotation_about_one_axis() {
    let (_, p) = plant();
    let no_thrust_no_torque = Actuation {
        thrust: 0.0,
        torque: [0.0; 3],
    };
    for axis in [idx::P, idx::Q, idx::R] {
        for w in [0.5, -3.0, 20.0] {
            let mut s = [0.0; N_STATES];
            s[axis] = w;
            let d = derivative(&p, &s, &no_thrust_no_torque);
            for rate in [idx::P, idx::Q, idx::R] {
                assert_eq!(
                    d[rate], 0.0,
                    "spin {w} about state {axis}: d[{rate}] = {}",
                    d[rate]
                );
            }
        }
    }
}

#[test]
fn gyroscopic_terms_follow_eq3_for_two_axis_rotation() {
    // p' = (Iy - Iz)/Ix r q, q' = (Iz - Ix)/Iy p r, r' = (Ix - Iy)/Iz p q.
    let (v, p) = plant();
    let a = Actuation {
        thrust: 0.0,
        torque: [0.0; 3],
    };
    let (pr, qr, rr) = (0.7, -1.3, 2.1);
    let mut s = [0.0; N_STATES];
    s[idx::P] = pr;
    s[idx::Q] = qr;
    s[idx::R] = rr;
    let d = derivative(&p, &s, &a);
    let want = [
        (v.iy - v.iz) / v.ix * rr * qr,
        (v.iz - v.ix) / v.iy * pr * rr,
        (v.ix - v.iy) / v.iz * pr * qr,
    ];
    for (i, st) in [idx::P, idx::Q, idx::R].into_iter().enumerate() {
        assert!((d[st] - want[i]).abs() < 1e-12, "{} vs {}", d[st], want[i]);
    }
    // Table 2 has Ix = Iy and Iz > Ix: with r q < 0 and p r > 0 both p' and q' are positive,
    // and yaw has no gyroscopic term at all.
    assert!(d[idx::P] > 0.0 && d[idx::Q] > 0.0 && d[idx::R] == 0.0);
}

#[test]
fn coriolis_terms_follow_eq3() {
    // (u, v, w)' = -(p, q, r) x (u, v, w) + gravity + forces.
    let (v, p) = plant();
    let mut rng = rng();
    for _ in 0..100 {
        let mut s = [0.0; N_STATES];
        for i in [idx::U, idx::V, idx::W, idx::P, idx::Q, idx::R] {
            s[i] = rng.random_range(-2.0..2.0);
        }
        let d = derivative(&p, &s, &hover(&v));
        let vel = Vector3::new(s[idx::U], s[idx::V], s[idx::W]);
        let omega = Vector3::new(s[idx::P], s[idx::Q], s[idx::R]);
        let want = -omega.cross(&vel); // level: gravity and hover thrust cancel
        let got = Vector3::new(d[idx::U], d[idx::V], d[idx::W]);
        assert!((got - want).norm() < 1e-12, "{got} vs {want}");
    }
}

#[test]
fn body_accelerations_rotate_into_eq4() {
    // At rest, eq. 3's body-frame accelerations rotated to the inertial frame must equal eq. 4:
    // (x, y, z)'' = -f_t/m R e_z + (0, 0, g).
    let (v, p) = plant();
    let mut rng = rng();
    for _ in 0..500 {
        let (phi, theta, psi) = random_angles(&mut rng);
        let thrust = rng.random_range(0.0..30.0);
        let mut s = [0.0; N_STATES];
        s[idx::PHI] = phi;
        s[idx::THETA] = theta;
        s[idx::PSI] = psi;
        let a = Actuation {
            thrust,
            torque: [0.0; 3],
        };
        let d = derivative(&p, &s, &a);
        let r = Rotation3::from_euler_angles(phi, theta, psi);
        let inertial = r * Vector3::new(d[idx::U], d[idx::V], d[idx::W]);
        let (sp, cp, st, ct, ss, cs) = (
            phi.sin(),
            phi.cos(),
            theta.sin(),
            theta.cos(),
            psi.sin(),
            psi.cos(),
        );
        let eq4 = Vector3::new(
            -thrust / v.mass * (sp * ss + cp * cs * st),
            -thrust / v.mass * (cp * ss * st - cs * sp),
            -thrust / v.mass * (cp * ct) + v.gravity,
        );
        assert!((inertial - eq4).norm() < 1e-11, "{inertial} vs eq. 4 {eq4}");
    }
}

#[test]
fn f32_derivative_tracks_f64() {
    let v = Vehicle::default();
    let p64: Plant<f64> = Plant::new(&v, &Wind::default());
    let p32: Plant<f32> = Plant::new(&v, &Wind::default());
    let mut rng = rng();
    for _ in 0..200 {
        let s: [f64; N_STATES] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let a = Actuation {
            thrust: rng.random_range(0.0..20.0),
            torque: [0.1, -0.05, 0.02],
        };
        let d64 = derivative(&p64, &s, &a);
        let a32 = Actuation {
            thrust: a.thrust as f32,
            torque: a.torque.map(|t| t as f32),
        };
        let d32 = derivative(&p32, &s.map(|x| x as f32), &a32);
        for i in 0..N_STATES {
            let tol = 1e-5 * (1.0 + d64[i].abs());
            assert!(((d32[i] as f64) - d64[i]).abs() < tol, "state {i}");
        }
    }
}

#[test]
fn rotor_mixing_round_trips_speeds_squared() {
    let v = Vehicle::default();
    let mut rng = rng();
    for _ in 0..1000 {
        let omega: [f64; 4] = std::array::from_fn(|_| rng.random_range(50.0..900.0));
        let a = rotor_mixing(&v, omega);
        let back = rotor_speeds_squared(&v, &a);
        for i in 0..4 {
            let want = omega[i] * omega[i];
            assert!(
                (back[i] - want).abs() < 1e-9 * want,
                "rotor {i}: {} vs {want}",
                back[i]
            );
        }
        // And the other way: forces -> speeds -> forces.
        let speeds = rotor_speeds_limited(&v, &a, f64::INFINITY);
        let again = rotor_mixing(&v, speeds);
        assert!((again.thrust - a.thrust).abs() < 1e-9 * a.thrust);
        for i in 0..3 {
            assert!((again.torque[i] - a.torque[i]).abs() < 1e-9 * a.thrust);
        }
    }
}

#[test]
fn rotor_mixing_matches_eq2_by_hand() {
    let v = Vehicle::default();
    let (b, l, d) = (v.thrust_coeff, v.arm_length, v.drag_coeff);
    // Equal speeds: thrust 4 b W^2, no torque; the speed that hovers is sqrt(m g / 4 b).
    let w_hover = (v.mass * v.gravity / (4.0 * b)).sqrt();
    let a = rotor_mixing(&v, [w_hover; 4]);
    assert!((a.thrust - v.mass * v.gravity).abs() < 1e-12);
    assert!(a.torque.iter().all(|t| t.abs() < 1e-15));
    // Only rotor 3 spinning: +tau_x, and the yaw drag of an "odd" rotor is negative.
    let a = rotor_mixing(&v, [0.0, 0.0, 100.0, 0.0]);
    assert!((a.thrust - b * 1e4).abs() < 1e-15);
    assert!((a.torque[0] - b * l * 1e4).abs() < 1e-15);
    assert_eq!(a.torque[1], 0.0);
    assert!((a.torque[2] + d * 1e4).abs() < 1e-15);
    // Only rotor 4: +tau_y and positive yaw drag.
    let a = rotor_mixing(&v, [0.0, 0.0, 0.0, 100.0]);
    assert_eq!(a.torque[0], 0.0);
    assert!((a.torque[1] - b * l * 1e4).abs() < 1e-15);
    assert!((a.torque[2] - d * 1e4).abs() < 1e-15);
}

#[test]
fn rotor_speed_limits_clamp() {
    let v = Vehicle::default();
    // A pure torque with no thrust needs negative squared speeds on some rotors.
    let a = Actuation {
        thrust: 0.0,
        torque: [0.1, 0.0, 0.0],
    };
    let s2 = rotor_speeds_squared(&v, &a);
    assert!(s2[0] < 0.0 && s2[2] > 0.0);
    let s = rotor_speeds_limited(&v, &a, 200.0);
    assert_eq!(s[0], 0.0);
    assert!(s.iter().all(|&w| (0.0..=200.0).contains(&w)));
    let big = Actuation {
        thrust: 1e3,
        torque: [0.0; 3],
    };
    assert_eq!(rotor_speeds_limited(&v, &big, 500.0), [500.0; 4]);
}
