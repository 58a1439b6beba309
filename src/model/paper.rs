//! The paper's tuned gains (Tables 4-5) and published results (Tables 6, 7, 11), used as the
//! defaults of `configs/paper-*.toml` and printed beside our numbers.

use crate::model::controller::{Gains, LpidLoop, NlpidLoop, PerLoop};

/// Table 5.
pub fn nlpid_gains() -> Gains {
    // The 12 parameters of each loop in eq. 19's order (k11, k12, k21, k22, k31, k32, mu1-3,
    // alpha1-3).
    let nl = NlpidLoop::from_array;
    Gains::Nlpid(PerLoop {
        x: nl([
            1.51, 0.04, 1.13, 0.18, 1.81e-6, 1e-6, 0.11, 0.08, 0.18, 0.93, 0.93, 0.95,
        ]),
        y: nl([
            1.38, 0.03, 2.51, 0.04, 5.72e-5, 8.69e-6, 0.08, 0.36, 0.6, 0.93, 0.92, 0.93,
        ]),
        z: nl([
            27.5, 8.76, 8.8, 4.71, 18.49, 10.02, 0.31, 0.36, 0.98, 0.96, 0.97, 0.97,
        ]),
        phi: nl([
            0.77, 0.06, 0.2, 0.04, 1.08, 0.08, 0.07, 0.56, 0.58, 0.96, 0.96, 0.97,
        ]),
        theta: nl([
            0.48, 0.03, 0.08, 0.12, 0.88, 0.11, 0.84, 1.43, 0.28, 0.96, 1.0, 0.97,
        ]),
        psi: nl([
            0.76, 0.16, 0.17, 0.11, 0.27, 0.08, 0.25, 0.46, 0.81, 0.98, 0.95, 0.92,
        ]),
    })
}

/// Table 4 (its columns are kp, ki, kd).
pub fn lpid_gains() -> Gains {
    let l = |kp, ki, kd| LpidLoop { kp, ki, kd };
    Gains::Lpid(PerLoop {
        x: l(0.28, 2.73e-6, 0.63),
        y: l(0.36, 1.56e-5, 0.88),
        z: l(184.02, 103.73, 22.5),
        phi: l(0.88, 0.9, 0.3),
        theta: l(0.62, 0.81, 0.05),
        psi: l(0.99, 0.49, 0.56),
    })
}

/// The paper's gains for a controller kind.
pub fn gains_for(kind: &str) -> Option<Gains> {
    match kind {
        "nlpid" => Some(nlpid_gains()),
        "lpid" => Some(lpid_gains()),
        _ => None,
    }
}

/// Published per-axis figures of one controller: Table 11 (ITAE, USQR for x, y, z, psi and
/// the OPI), Table 6 (rise, settling, overshoot for x, y, z, psi) and Table 7 (phi/theta peaks).
#[derive(Debug, Clone, Copy)]
pub struct Published {
    /// ITAE of x, y, z, psi (Table 11).
    pub itae: [f64; 4],
    /// USQR ("ISU") of x, y, z, psi (Table 11).
    pub usqr: [f64; 4],
    pub opi: f64,
    /// t_r, s, of x, y, z, psi (Table 6).
    pub rise_s: [f64; 4],
    /// t_s, s (Table 6).
    pub settle_s: [f64; 4],
    /// M_p, % (Table 6).
    pub overshoot_pct: [f64; 4],
    /// Table 7, captioned "Roll and Pitch responses" but with rows printed as "theta" and
    /// "psi": read as phi (first row) and theta (second row), the labels shifted by one;
    /// our responses agree in sign pattern and ordering of magnitudes with that reading
    /// (docs/reproduction.md). (min, max) in rad.
    pub phi_peaks: (f64, f64),
    pub theta_peaks: (f64, f64),
}

/// The axes Tables 6 and 11 report, as indices into the six loops.
pub const TABLE_AXES: [usize; 4] = [0, 1, 2, 5];

pub fn published(kind: &str) -> Option<Published> {
    match kind {
        "lpid" => Some(Published {
            itae: [14.285931, 7.498694, 0.059225, 1.377493],
            usqr: [0.134411, 0.323482, 5197.496, 0.030779],
            opi: 3.6476,
            rise_s: [6.546, 1.934, 0.194, 0.681],
            settle_s: [13.679, 9.748, 0.314, 5.660],
            overshoot_pct: [7.471, 19.375, 1.531, 19.014],
            phi_peaks: (-8.292e-2, 3.91e-1),
            theta_peaks: (-9.195e-1, 4.385e-1),
        }),
        "nlpid" => Some(Published {
            itae: [0.438883, 1.066173, 0.152148, 0.506028],
            usqr: [0.381936, 1.226223, 4516.303, 0.037517],
            opi: 0.5894,
            rise_s: [1.152, 1.572, 0.677, 0.252],
            settle_s: [4.657, 3.023, 1.283, 3.840],
            overshoot_pct: [0.505, 0.195, 0.505, 8.152],
            phi_peaks: (-3.951e-2, 7.402e-2),
            theta_peaks: (-3.775e-1, 1.065e-1),
        }),
        _ => None,
    }
}

/// The circle case's published steady-state errors, % (e_x, e_y, e_z).
pub fn circle_steady_state_pct(kind: &str) -> Option<[f64; 3]> {
    match kind {
        "lpid" => Some([27.0, 18.0, 0.0]),
        "nlpid" => Some([0.56, 4.12, 0.0]),
        _ => None,
    }
}
