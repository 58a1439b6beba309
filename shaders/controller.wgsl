// controller.wgsl: twin of src/model/controller.rs, the NLPID law of eq. 6 on the genome of
// this invocation.

// The clamp of the exp argument of the nonlinear gain.
const EXP_ARG_MAX: f32 = 80.0;
// Genes per genome: six loops of twelve NLPID parameters.
const GENOME_LEN: u32 = 72u;

// src/model/controller.rs nonlinear_gain: k1 + k2 / (1 + exp(min(mu beta^2, EXP_ARG_MAX))).
// k2 == 0 (every LPID gain) skips the exp: the same value, exactly.
fn nonlinear_gain(k1: f32, k2: f32, mu: f32, beta: f32) -> f32 {
    if (k2 == 0.0) {
        return k1;
    }
    let arg = min(mu * beta * beta, EXP_ARG_MAX);
    return k1 + k2 / (1.0 + exp(arg));
}

// src/model/controller.rs signed_power: pow of |beta| only, sign restored; alpha == 1 exact.
fn signed_power(beta: f32, alpha: f32) -> f32 {
    let a = abs(beta);
    var mag = 0.0;
    if (a != 0.0) {
        if (alpha == 1.0) {
            mag = a;
        } else {
            mag = pow(a, alpha);
        }
    }
    return select(mag, -mag, beta < 0.0);
}

fn nlpid_term(k1: f32, k2: f32, mu: f32, alpha: f32, beta: f32) -> f32 {
    return nonlinear_gain(k1, k2, mu, beta) * signed_power(beta, alpha);
}

// Eq. 6 for loop l, parameters in genome order (k11 k12 k21 k22 | k31 k32 mu1 mu2 |
// mu3 a1 a2 a3: three vec4s per loop).
fn nlpid(l: u32, e: f32, ed: f32, ei: f32) -> f32 {
    let g0 = gk[3u * l];
    let g1 = gk[3u * l + 1u];
    let g2 = gk[3u * l + 2u];
    return nlpid_term(g0.x, g0.y, g1.z, g2.y, e)
        + nlpid_term(g0.z, g0.w, g1.w, g2.z, ed)
        + nlpid_term(g1.x, g1.y, g2.x, g2.w, ei);
}

fn nlpid3(l0: u32, e: vec3<f32>, ed: vec3<f32>, ei: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        nlpid(l0, e.x, ed.x, ei.x),
        nlpid(l0 + 1u, e.y, ed.y, ei.y),
        nlpid(l0 + 2u, e.z, ed.z, ei.z),
    );
}
