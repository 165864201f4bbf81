//! One turbine's wake: its initial widths, near-wake length, skew and deflection, and the
//! squared velocity deficits `W_t²` it adds at a downstream rotor's sample points.

use super::{GRID, POINTS, Turbine, WakeParams, WakeRow};
use std::f64::consts::SQRT_2;

/// The yaw- and thrust-dependent constants of one turbine's wake.
#[derive(Clone, Copy, Debug)]
pub(super) struct Source {
    x: f64,
    y: f64,
    /// Ct·cos γ_m.
    ct_c: f64,
    tan_g: f64,
    s0: f64,
    pub(super) sigma_y0: f64,
    pub(super) sigma_z0: f64,
    /// Far-wake start (absolute x); relative to `x` in [`WakeGeometry`].
    pub(super) x0: f64,
    pub(super) theta: f64,
    pub(super) delta0: f64,
    /// Initial near-wake width 0.501 D √(Ct/2).
    sigma_near: f64,
    /// Whether the turbine has a wake at all (Ct·c > 0).
    active: bool,
}

impl Source {
    pub(super) fn new(p: &WakeParams, x: f64, y: f64, ct: f64, yaw_deg: f64) -> Self {
        let d = p.rotor_diameter;
        let ti = p.turbulence_intensity;
        let gamma_m = -yaw_deg.to_radians();
        let c = gamma_m.cos();
        let ct_c = ct * c;
        let s1 = (1.0 - ct_c).sqrt();
        let s0 = (1.0 - ct).sqrt();
        let sigma_z0 = d / 2.0 * (ct_c / (2.0 * (1.0 - s1) * (1.0 + s0))).sqrt();
        let sigma_y0 = sigma_z0 * c;
        let near = d * c * (1.0 + s1) / (SQRT_2 * (4.0 * p.alpha * ti + 2.0 * p.beta * (1.0 - s0)));
        let theta = 0.6 * gamma_m * (1.0 - s1) / c;
        let delta0 = theta.tan() * near;
        Self {
            x,
            y,
            ct_c,
            tan_g: gamma_m.tan(),
            s0,
            sigma_y0,
            sigma_z0,
            x0: x + near,
            theta,
            delta0,
            sigma_near: 0.501 * d * (ct / 2.0).sqrt(),
            active: ct_c > 0.0 && ct <= 1.0 && c > 0.0,
        }
    }

    /// Adds `W_t²` at the 16 rotor points of `target` to `w2` (index `height·4 + lateral`).
    pub(super) fn add_squared_deficits(
        &self,
        row: &WakeRow,
        target: &Turbine,
        w2: &mut [f64; POINTS],
    ) {
        if !self.active {
            return;
        }
        let p = &row.params;
        let d2 = p.rotor_diameter * p.rotor_diameter;
        let x = target.x;
        if x >= self.x0 {
            let k = p.wake_growth();
            let grow = k * (x - self.x0);
            let sy = grow + self.sigma_y0;
            let sz = grow + self.sigma_z0;
            let amp = 1.0 - (1.0 - self.ct_c / (8.0 * sy * sz / d2)).max(0.0).sqrt();
            let r = (sy * sz / (self.sigma_y0 * self.sigma_z0)).sqrt();
            let inv_2sy2 = 1.0 / (2.0 * sy * sy);
            let inv_2sz2 = 1.0 / (2.0 * sz * sz);
            for (h, (&ul, &dz2)) in row.free.iter().zip(&row.dz2).enumerate() {
                let delta = self.delta0 + self.far_deflection(ul, p.wind_speed, k, r);
                let scale = ul * amp;
                let zterm = dz2 * inv_2sz2;
                for (l, &off) in row.offsets.iter().enumerate() {
                    let dy = target.y + off - self.y - delta;
                    let wt = scale * (-(dy * dy) * inv_2sy2 - zterm).exp();
                    w2[h * GRID + l] += wt * wt;
                }
            }
        } else {
            for (h, (&ul, &dz2)) in row.free.iter().zip(&row.dz2).enumerate() {
                for (l, &off) in row.offsets.iter().enumerate() {
                    let y = target.y + off;
                    let x_r = self.x + (y - self.y) * self.tan_g;
                    if x < x_r {
                        continue;
                    }
                    let span = self.x0 - x_r;
                    let up = (x - x_r) / span;
                    let down = (self.x0 - x) / span;
                    let sy = down * self.sigma_near + up * self.sigma_y0;
                    let sz = down * self.sigma_near + up * self.sigma_z0;
                    let delta = up * self.delta0;
                    let amp = 1.0 - (1.0 - self.ct_c / (8.0 * sy * sz / d2)).max(0.0).sqrt();
                    let dy = y - self.y - delta;
                    let wt =
                        ul * amp * (-(dy * dy) / (2.0 * sy * sy) - dz2 / (2.0 * sz * sz)).exp();
                    w2[h * GRID + l] += wt * wt;
                }
            }
        }
    }

    /// The far-wake deflection beyond δ0 at local free-stream speed `ul`.
    fn far_deflection(&self, ul: f64, u_inf: f64, k: f64, r: f64) -> f64 {
        let c0 = 1.0 - self.s0 * ul / u_inf;
        let m0 = c0 * (2.0 - c0);
        let e0 = c0 * c0 - 3.0 * (1.0f64 / 12.0).exp() * c0 + 3.0 * (1.0f64 / 3.0).exp();
        let s = self.sigma_y0 * self.sigma_z0;
        if m0 > 1e-8 {
            // As published.
            let m = m0.sqrt();
            (self.theta * e0 / 5.2)
                * (s / (k * k * m0)).sqrt()
                * ((1.6 + m) * (1.6 * r - m) / ((1.6 - m) * (1.6 * r + m))).ln()
        } else {
            // ln(…)/√M0 continued analytically through M0 = 0 (see [`WakeRow`]'s docs).
            let a = 1.0 / 1.6;
            let b = 1.0 / (1.6 * r);
            let g = if m0 < -1e-8 {
                let mu = (-m0).sqrt();
                2.0 * ((a * mu).atan() - (b * mu).atan()) / mu
            } else {
                2.0 * (a - b) + 2.0 / 3.0 * (a * a * a - b * b * b) * m0
            };
            (self.theta * e0 / 5.2) * s.sqrt() / k * g
        }
    }
}
