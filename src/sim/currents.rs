//! Vehicles whose magnetometer sees a field that follows a current, not
//! the heading: a drone's motors, an electric car's traction current, a
//! car's switched loads. Each is a [`vehicle_draw`] scenario whose
//! readings get `sum_k c_k a_k` added, `a_k` the auxiliary inputs a
//! profile of the vehicle's gives (amps, or a relay's 0/1) and `c_k` a
//! fixed 3-D field per unit; without it, the same draw is the same vehicle
//! without interference, reading for reading.

use super::vehicle::{vehicle_draw, VehicleConfig, VehicleSample};
use super::Rng;

/// What the auxiliary inputs of a scenario follow.
///
/// ```
/// use magcal::sim::CurrentProfile;
/// assert_eq!(CurrentProfile::Drone.inputs(), 1);
/// assert_eq!(CurrentProfile::SwitchedLoads.inputs(), 2);
/// assert!(CurrentProfile::ElectricCar.largest() > CurrentProfile::Drone.largest());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurrentProfile {
    /// A drone's battery current: hover near 15 A, climbs to 40 A,
    /// descents near 10 A (one input, amps).
    Drone,
    /// An electric car's traction current: -100 A regenerating to 300 A
    /// accelerating (one input, amps).
    ElectricCar,
    /// A car's switched loads: a fan and a rear-window heater, each on or
    /// off for stretches (two inputs, 0 or 1).
    SwitchedLoads,
}

impl CurrentProfile {
    /// Inputs the profile gives.
    pub fn inputs(self) -> usize {
        match self {
            CurrentProfile::Drone | CurrentProfile::ElectricCar => 1,
            CurrentProfile::SwitchedLoads => 2,
        }
    }

    /// The largest magnitude each input takes.
    pub fn largest(self) -> f64 {
        match self {
            CurrentProfile::Drone => 40.0,
            CurrentProfile::ElectricCar => 300.0,
            CurrentProfile::SwitchedLoads => 1.0,
        }
    }
}

/// A scenario: the vehicle, the profile and how strong its field is.
///
/// ```
/// use magcal::sim::{currents_draw, CurrentsConfig};
/// let drone = currents_draw(&CurrentsConfig::drone(0.6), 1);
/// assert_eq!(drone.per_unit.len(), 1);
/// assert!(!drone.stationary.is_empty());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentsConfig {
    /// The vehicle without the interference.
    pub vehicle: VehicleConfig,
    /// What the inputs follow.
    pub profile: CurrentProfile,
    /// The interfering field at each input's largest magnitude, in
    /// horizontal-field units (0.3 to 1.0: 30 to 100 % of the horizontal
    /// field); 0 is the vehicle without interference.
    pub interference: f64,
    /// Readings of the stationary procedure (held still at one heading,
    /// the inputs run up and down), drawn beside the training samples.
    pub stationary_samples: usize,
}

impl CurrentsConfig {
    /// A drone: attitude up to 15 degrees (the 3-D form), hard iron about
    /// the field's size, the battery current at 40 A giving
    /// `interference` of the horizontal field (at a horizontal field of
    /// 20 uT, 1.0 is 0.5 uT per amp).
    pub fn drone(interference: f64) -> Self {
        CurrentsConfig {
            vehicle: VehicleConfig {
                tilt_deg: 15.0,
                hard_iron_ratio: 1.0,
                hard_iron_vertical: 0.8,
                soft_iron: 0.1,
                tilt_noise_deg: 0.2,
                ..VehicleConfig::car(0.0, 0.0)
            },
            profile: CurrentProfile::Drone,
            interference,
            stationary_samples: 400,
        }
    }

    /// An electric car: 3 degrees of tilt (the levelled form with tilt
    /// terms), hard iron three times the field, the traction current at
    /// 300 A giving `interference` of the horizontal field.
    pub fn electric_car(interference: f64) -> Self {
        CurrentsConfig {
            vehicle: VehicleConfig::car(3.0, 0.0),
            profile: CurrentProfile::ElectricCar,
            interference,
            stationary_samples: 400,
        }
    }

    /// A level car with two switched loads, each giving `interference` of
    /// the horizontal field when on.
    pub fn switched_loads(interference: f64) -> Self {
        CurrentsConfig {
            vehicle: VehicleConfig::car(0.0, 0.0),
            profile: CurrentProfile::SwitchedLoads,
            interference,
            stationary_samples: 400,
        }
    }
}

/// One reading of a currents scenario.
///
/// ```
/// use magcal::sim::{currents_draw, CurrentsConfig};
/// let car = currents_draw(&CurrentsConfig::electric_car(1.0), 1);
/// let amps: Vec<f64> = car.training.iter().map(|s| s.aux[0]).collect();
/// assert!(amps.iter().all(|a| (-100.0..=300.0).contains(a)));
/// assert!(car.training.iter().all(|s| s.aux[1] == 0.0)); // one input
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentSample {
    /// The reading with the interference (and everything else of
    /// [`VehicleSample`]).
    pub sample: VehicleSample,
    /// The auxiliary inputs (the profile's [`CurrentProfile::inputs`] of
    /// them, the rest 0).
    pub aux: [f64; 4],
}

/// A drawn currents scenario.
///
/// ```
/// use magcal::{Calibrator, Config};
/// use magcal::sim::{currents_draw, CurrentsConfig};
/// let car = currents_draw(&CurrentsConfig::electric_car(0.6), 2);
/// let mut cal = Calibrator::new(Config { aux_inputs: 1, ..Config::default() })?;
/// for c in &car.training {
///     let s = &c.sample;
///     cal.add_mag_sample_aux(s.mag, s.roll_deg, s.pitch_deg, s.reference_deg, &c.aux[..1])?;
/// }
/// cal.train()?;
/// let x = &car.test[0];
/// let h = cal.correct_mag_aux(x.sample.mag, x.sample.roll_deg, x.sample.pitch_deg, &x.aux[..1])?;
/// assert!(magcal::wrap_180(h - x.sample.true_deg).abs() < 2.0);
/// # Ok::<(), magcal::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct CurrentsScenario {
    /// Training samples, in time order.
    pub training: Vec<CurrentSample>,
    /// Noise-free, undisturbed readings at fresh headings, tilts and
    /// currents.
    pub test: Vec<CurrentSample>,
    /// The stationary procedure's readings: level, at one heading, the
    /// inputs run up and down.
    pub stationary: Vec<CurrentSample>,
    /// The field per unit of each input, horizontal-field units, body axes.
    pub per_unit: Vec<[f64; 3]>,
}

/// The inputs at time `t` (0 to 1 over the training) of `profile`, with
/// `phase` the draw's own.
fn profile_at(profile: CurrentProfile, t: f64, phase: [f64; 3]) -> [f64; 4] {
    use std::f64::consts::TAU;
    match profile {
        CurrentProfile::Drone => {
            // Climbs (to 40 A) and descents (to 10 A) about a 15 A hover.
            let climb = (TAU * 6.3 * t + phase[0]).sin().max(0.0).powi(2);
            let descent = (TAU * 4.1 * t + phase[1]).sin().max(0.0).powi(2);
            let gust = 1.5 * (TAU * 37.0 * t + phase[2]).sin();
            [
                (15.0 + 25.0 * climb - 5.0 * descent + gust).clamp(10.0, 40.0),
                0.0,
                0.0,
                0.0,
            ]
        }
        CurrentProfile::ElectricCar => {
            let drive = 100.0
                + 150.0 * (TAU * 7.7 * t + phase[0]).sin()
                + 80.0 * (TAU * 17.3 * t + phase[1]).sin();
            [drive.clamp(-100.0, 300.0), 0.0, 0.0, 0.0]
        }
        CurrentProfile::SwitchedLoads => {
            let on = |f: f64, p: f64| f64::from(u8::from((TAU * f * t + p).sin() > 0.2));
            [on(5.3, phase[0]), on(8.9, phase[1]), 0.0, 0.0]
        }
    }
}

/// Draws a currents scenario reproducibly from `seed`: [`vehicle_draw`] of
/// the vehicle (the same sensor, headings and noise as without the
/// interference), the inputs of the profile, their field added.
pub fn currents_draw(cfg: &CurrentsConfig, seed: u64) -> CurrentsScenario {
    let mut rng = Rng::new(seed ^ 0xc0ff_ee00_a11c_0de5);
    let phase = [
        rng.range(0.0, 6.3),
        rng.range(0.0, 6.3),
        rng.range(0.0, 6.3),
    ];
    let inputs = cfg.profile.inputs();
    let per_unit: Vec<[f64; 3]> = (0..inputs)
        .map(|_| {
            let (a, e) = (rng.range(0.0, 6.3), rng.range(-1.0, 1.0));
            let size = cfg.interference / cfg.profile.largest();
            [
                size * e.cos() * a.cos(),
                size * e.cos() * a.sin(),
                size * e.sin(),
            ]
        })
        .collect();
    let add = |x: &VehicleSample, aux: [f64; 4]| {
        let mut sample = *x;
        for (c, a) in per_unit.iter().zip(aux) {
            for j in 0..3 {
                sample.mag[j] += c[j] * a;
            }
        }
        CurrentSample { sample, aux }
    };
    let drawn = vehicle_draw(&cfg.vehicle, seed);
    let n = drawn.training.len().max(1) as f64;
    let training = drawn
        .training
        .iter()
        .enumerate()
        .map(|(i, x)| add(x, profile_at(cfg.profile, i as f64 / n, phase)))
        .collect();
    let test = drawn
        .test
        .iter()
        .map(|x| {
            let t = rng.uniform();
            add(
                x,
                profile_at(cfg.profile, t, [phase[2], phase[0], phase[1]]),
            )
        })
        .collect();
    // Held still, level, at one heading: the same sensor (the draw's first
    // numbers), the inputs run up and down.
    let still = VehicleConfig {
        samples: cfg.stationary_samples,
        turns: 0.0,
        tilt_deg: 0.0,
        ..cfg.vehicle.clone()
    };
    let held = vehicle_draw(&still, seed);
    let m = cfg.stationary_samples.max(1) as f64;
    let stationary = held
        .training
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let ramp = (std::f64::consts::PI * 3.0 * i as f64 / m).sin().abs();
            let mut aux = [0.0; 4];
            for (k, a) in aux.iter_mut().enumerate().take(inputs) {
                *a = match cfg.profile {
                    CurrentProfile::SwitchedLoads => {
                        f64::from(u8::from((i / (37 + 23 * k)) % 2 == 0))
                    }
                    profile => profile.largest() * ramp,
                };
            }
            add(x, aux)
        })
        .collect();
    CurrentsScenario {
        training,
        test,
        stationary,
        per_unit,
    }
}
