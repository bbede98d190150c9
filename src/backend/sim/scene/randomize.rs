//! Per-trial randomization of a scenario within its declared ranges.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Scenario;

/// A uniform draw within ±`half_width`; 0 for a zero, negative or non-finite width. One unit
/// draw is taken whatever the width, so enabling one range does not shift the others.
fn jitter(rng: &mut ChaCha8Rng, half_width: f64) -> f64 {
    let u: f64 = rng.random_range(-1.0..=1.0);
    if half_width.is_finite() && half_width > 0.0 {
        u * half_width
    } else {
        0.0
    }
}

impl Scenario {
    /// A copy for one trial: the start pose, every object's x, y and yaw, every light's
    /// intensity and the IR noise sigma each drawn uniformly within ± the `randomize` ranges
    /// around their nominal values (intensity and sigma never below 0), from
    /// `ChaCha8Rng::seed_from_u64(trial_seed)`; `seed` becomes `trial_seed`. The same seed
    /// always gives the same scenario. Object heights are kept.
    pub fn randomized(&self, trial_seed: u64) -> Scenario {
        let mut rng = ChaCha8Rng::seed_from_u64(trial_seed);
        let r = self.randomize;
        let mut s = self.clone();
        s.seed = trial_seed;
        s.start.x_m += jitter(&mut rng, r.start_xy_m);
        s.start.y_m += jitter(&mut rng, r.start_xy_m);
        s.start.yaw_rad += jitter(&mut rng, r.start_yaw_rad);
        for o in &mut s.objects {
            o.position_m[0] += jitter(&mut rng, r.object_xy_m);
            o.position_m[1] += jitter(&mut rng, r.object_xy_m);
            o.yaw_rad += jitter(&mut rng, r.object_yaw_rad);
        }
        for l in &mut s.lights {
            l.intensity = (l.intensity + jitter(&mut rng, r.light_intensity)).max(0.0);
        }
        s.noise.ir_sigma_v = (s.noise.ir_sigma_v + jitter(&mut rng, r.ir_sigma_v)).max(0.0);
        s
    }
}
