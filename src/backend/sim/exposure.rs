//! Exposure: a digital gain of 2^ev on the camera's 8-bit output, saturating at 255.

/// Multiplies every 8-bit value of `rgb` by 2^`exposure_ev` (rounded, saturating at 255): the
/// scenario's `camera.exposure_ev` stops of gain applied to the encoded image, as a camera's
/// digital gain after its tone curve. 0 EV leaves the image untouched.
pub(super) fn apply_exposure(rgb: &mut [u8], exposure_ev: f64) {
    if exposure_ev == 0.0 || !exposure_ev.is_finite() {
        return;
    }
    let gain = exposure_ev.exp2();
    let table: [u8; 256] =
        std::array::from_fn(|b| (b as f64 * gain).round().clamp(0.0, 255.0) as u8);
    for v in rgb {
        *v = table[usize::from(*v)];
    }
}

#[cfg(test)]
mod tests {
    use super::apply_exposure;

    #[test]
    fn one_stop_doubles_and_saturates() {
        let mut v = vec![0, 10, 100, 127, 128, 200, 255];
        apply_exposure(&mut v, 1.0);
        assert_eq!(v, vec![0, 20, 200, 254, 255, 255, 255]);
        let mut w = vec![0, 10, 101, 255];
        apply_exposure(&mut w, -1.0);
        assert_eq!(w, vec![0, 5, 51, 128]);
        let mut same = vec![3, 77, 250];
        apply_exposure(&mut same, 0.0);
        assert_eq!(same, vec![3, 77, 250]);
    }
}
