//! What a field model learnt of the sensor, as the report carries it: data
//! the field fits fill in and the report hands on.

use serde::{Deserialize, Serialize};

/// Which form of the field model a training fitted.
///
/// ```
/// use magcal::FieldVariant;
///
/// // What a report's `field.variant` says about the vehicle.
/// let describe = |variant: FieldVariant| match variant {
///     FieldVariant::Levelled => "stays level",
///     FieldVariant::LevelledTilt => "tilts by a few degrees",
///     FieldVariant::Body => "its attitude varies widely",
/// };
/// assert_eq!(describe(FieldVariant::default()), "stays level");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldVariant {
    /// The levelled field `m_h = P u(psi) + q` of a vehicle that stays
    /// level (the vertical hard iron is not observable, and does not matter).
    #[default]
    Levelled,
    /// The levelled field with tilt terms, `+ K t`, `t = (sin pitch, sin
    /// roll)`: a vehicle tilting by a few degrees (a car).
    LevelledTilt,
    /// The body-frame field in 3-D, `m = S R^T n + b`: attitudes that vary
    /// widely (a boat, a drone, a hand-held device).
    Body,
}

/// What a field model learnt of the sensor, in the magnetometer's units.
///
/// ```
/// use magcal::{Calibrator, Config, FieldVariant};
///
/// // A level car's magnetometer (x forward, y right, z down, uT): hard iron
/// // (25, -18, 10), some soft iron, the Earth's horizontal field 20 uT.
/// let reading = |heading_deg: f64| {
///     let (north, east) = (20.0 * heading_deg.to_radians().cos(), -20.0 * heading_deg.to_radians().sin());
///     [1.10 * north + 0.05 * east + 25.0, 0.05 * north + 0.95 * east - 18.0, 55.0]
/// };
/// let mut cal = Calibrator::new(Config::default())?;
/// for i in 0..720 {
///     let course = (i % 360) as f64;
///     let mut m = reading(course);
///     m[0] += ((i * 37) % 11) as f64 * 0.04 - 0.2; // noise
///     cal.add_mag_sample(m, 0.0, 0.0, course)?;
/// }
/// let field = cal.train()?.field.expect("a field model");
/// assert_eq!(field.variant, FieldVariant::Levelled);
/// assert!(!field.reference_free);
/// // The levelled hard iron, in the magnetometer's units.
/// assert!((field.hard_iron[0] - 25.0).abs() < 0.5 && (field.hard_iron[1] + 18.0).abs() < 0.5);
/// assert!(field.field_residual_deg < 1.0 && field.coverage > 0.9);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FieldCalibration {
    /// The form fitted, chosen from how much the samples' attitude varied.
    pub variant: FieldVariant,
    /// Soft iron, 3x3 row-major. `Body`: `S`, normalised to determinant 1.
    /// Levelled forms: `P` (soft iron and scale factors of the levelled
    /// field, declination and mounting yaw folded in) in the top-left 2x2,
    /// zeros elsewhere.
    pub soft_iron: [f64; 9],
    /// Hard iron. `Body`: `b`, 3-D. Levelled forms: `q`, the levelled hard
    /// iron, and 0.
    pub hard_iron: [f64; 3],
    /// `LevelledTilt`: `K`, 2x2 row-major, columns pitch and roll (how tilt
    /// moves the levelled field: the vertical hard iron, and the vertical
    /// field through soft iron); zero in a column not observable, and for
    /// the other forms.
    pub tilt_terms: [f64; 4],
    /// The Earth field's horizontal strength the fit implies.
    pub field_strength: f64,
    /// RMS distance of the kept samples' field from the model.
    pub field_residual: f64,
    /// The heading error that residual amounts to, degrees (the angle it
    /// subtends at the field's strength).
    #[serde(default)]
    pub field_residual_deg: f64,
    /// How much of the circle (levelled forms: 10-degree sectors of
    /// heading) or of the sphere (`Body`: 72 equal-area cells of the
    /// calibrated field's direction in the sensor's axes) the kept samples
    /// cover, 0 to 1. A level vehicle's readings cover a band of the
    /// sphere at most, which is why it gets a levelled form.
    #[serde(default)]
    pub coverage: f64,
    /// RMS over the kept samples of how far each reading's field lies from
    /// the fitted Earth field, relative to its strength (magnitude, and in
    /// 3-D the dip): the noise level against which a live reading's misfit
    /// counts as a disturbance in its accuracy
    /// ([`Calibrator::correct_mag_with_accuracy`](crate::Calibrator::correct_mag_with_accuracy)).
    #[serde(default)]
    pub misfit_rms: f64,
    /// True when the hard and soft iron were fitted without a reference
    /// heading (the shape of the readings alone): the model's heading is
    /// then the magnetic heading, plus the one offset that referenced
    /// samples, if any, fixed.
    #[serde(default)]
    pub reference_free: bool,
}
