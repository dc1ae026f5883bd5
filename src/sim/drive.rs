//! Real drives, simulated: a phone in a car mount on routes that look like
//! the ones users drive, as [`VehicleConfig`](super::VehicleConfig)'s
//! circles do not.
//!
//! What real drives have that the circles lack, each modelled because it
//! made a real drive fail (issue 21):
//! - **routes**: an urban grid of short legs and quick 90-degree turns,
//!   a highway hour that keeps mostly one direction, roundabouts, parking;
//!   a ten-minute window covers 20 to 160 degrees of heading, and turns are
//!   a few seconds long;
//! - **1 Hz means of a faster magnetometer** (10 Hz inside), so a turn's
//!   second averages readings over 20 degrees of heading;
//! - **GNSS course** as the reference: its noise grows as the speed falls
//!   (about `COURSE_NOISE_MPS / speed` degrees, and meaningless when
//!   stopped), and it lags the heading by about a second, which in a turn
//!   is tens of degrees; the receiver reports its own accuracy as u-blox's
//!   `headAcc` and Android's `bearingAccuracy` do;
//! - **the mount**: the phone tilted 5 to 15 degrees in the car, turned
//!   on it, its accelerometer's tilt pulled by the turns' and the brakes'
//!   accelerations;
//! - **the car's electrics** switched on and off at random (fans, heaters,
//!   the rear window), each a field of its own while on;
//! - **one signature change** (a device plugged in) at a drawn moment;
//! - **hard iron 3 to 8 times the horizontal field**, as phones in cars
//!   have.
//!
//! Axes and units follow [`super::vehicle`]: body x forward, y right, z
//! down; fields in units of the Earth's horizontal field.

use super::vehicle::Sensor;
use super::Rng;
use crate::angle::{wrap_180, wrap_360};

/// The kinds of route [`drive_draw`] drives.
///
/// ```
/// use magcal::sim::Route;
/// assert_eq!(Route::all().len(), 4);
/// assert_eq!(Route::UrbanGrid.name(), "urban grid");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// Blocks of 80 to 300 m at 8 to 14 m/s, 90-degree turns left and
    /// right, stops at lights: every heading of a grid, four of them most.
    UrbanGrid,
    /// A highway that keeps within about 40 degrees of one direction for
    /// most of the drive, gentle curves at 30 m/s, then a few turns into
    /// town at the end: its first half covers far less than the circle.
    Highway,
    /// Straight roads between roundabouts (a three-quarter circle at 7 m/s
    /// each): the whole circle, a few seconds at each heading.
    Roundabouts,
    /// A commute: parking, town, a highway stretch, roundabouts, town,
    /// parking.
    Commute,
}

impl Route {
    /// Every route, for tables.
    pub fn all() -> [Route; 4] {
        [
            Route::UrbanGrid,
            Route::Highway,
            Route::Roundabouts,
            Route::Commute,
        ]
    }

    /// A short name for tables and figures.
    pub fn name(self) -> &'static str {
        match self {
            Route::UrbanGrid => "urban grid",
            Route::Highway => "highway",
            Route::Roundabouts => "roundabouts",
            Route::Commute => "commute",
        }
    }
}

/// The knobs of a simulated drive; [`DriveConfig::new`] gives a phone in a
/// car on `route`.
///
/// The switched loads' field is at most 0.15 of the horizontal field
/// (about 3 uT): a rear-window heater's 15 A a metre from the phone makes
/// `mu0 I / (2 pi r)` = 3 uT, a fan motor less. Loads twice that strong,
/// on a third of the time, are no longer disturbances a robust fit can
/// tell apart from the sensor: a fit that knows which readings they hit
/// then does 1 to 2 degrees better (median) than any that does not.
///
/// ```
/// use magcal::sim::{drive_draw, DriveConfig, Route};
/// // The roundabouts without their signature change.
/// let cfg = DriveConfig { change_at: 2.0, ..DriveConfig::new(Route::Roundabouts) };
/// let drive = drive_draw(&cfg, 1);
/// assert_eq!(drive.change_index, drive.samples.len());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DriveConfig {
    /// The route.
    pub route: Route,
    /// Length of the drive, minutes.
    pub minutes: f64,
    /// Magnetometer samples a second, averaged into each 1 Hz reading.
    pub sensor_hz: usize,
    /// Horizontal hard iron, drawn uniform in this range (horizontal-field
    /// units).
    pub hard_iron_ratio: (f64, f64),
    /// The phone's tilt in its mount, degrees, drawn uniform in this range
    /// for pitch and for roll (either sign).
    pub mount_tilt_deg: (f64, f64),
    /// Soft-iron matrix entries are `I + U(-soft_iron, soft_iron)`.
    pub soft_iron: f64,
    /// Standard deviation of each magnetometer axis' noise per 10 Hz sample.
    pub noise_sd: f64,
    /// GNSS course noise, degrees at 1 m/s: the noise is this over the
    /// speed, at least `course_noise_floor_deg`.
    pub course_noise_mps: f64,
    /// The course noise at speed, degrees.
    pub course_noise_floor_deg: f64,
    /// How far the course lags the heading, seconds (the receiver's
    /// velocity filter).
    pub course_lag_s: f64,
    /// Switched electrics: how many loads, and the most field one adds
    /// while on (horizontal-field units).
    pub switched_loads: usize,
    /// See `switched_loads`.
    pub load_field_max: f64,
    /// The signature change: where in the drive it happens (0 to 1, beyond
    /// 1 never) and the most hard iron it adds (horizontal-field units).
    pub change_at: f64,
    /// See `change_at`.
    pub change_max: f64,
}

/// Below this speed, m/s, a receiver's course says nothing.
pub(crate) const STOPPED_MPS: f64 = 0.5;

impl DriveConfig {
    /// A phone in a car mount on `route`, for 40 minutes (90 on the
    /// highway), with two switched loads and a signature change 70 % of the
    /// way through.
    pub fn new(route: Route) -> Self {
        DriveConfig {
            route,
            minutes: if route == Route::Highway { 90.0 } else { 40.0 },
            sensor_hz: 10,
            hard_iron_ratio: (3.0, 8.0),
            mount_tilt_deg: (5.0, 15.0),
            soft_iron: 0.08,
            noise_sd: 0.03,
            course_noise_mps: 5.0,
            course_noise_floor_deg: 0.3,
            course_lag_s: 0.8,
            switched_loads: 2,
            load_field_max: 0.15,
            change_at: 0.7,
            change_max: 1.0,
        }
    }
}

/// One second of a simulated drive, as the phone and the receiver report
/// it.
///
/// ```
/// use magcal::sim::{drive_draw, DriveConfig, Route};
/// let drive = drive_draw(&DriveConfig::new(Route::UrbanGrid), 1);
/// let moving = drive.samples.iter().filter(|s| s.speed_mps >= 2.0);
/// // A moving car's course is stated to within a few degrees.
/// assert!(moving.clone().all(|s| s.course_accuracy_deg < 3.0));
/// assert!(moving.count() > drive.samples.len() / 2);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSample {
    /// Seconds since the start.
    pub time_s: f64,
    /// The second's mean body-frame magnetometer reading.
    pub mag: [f64; 3],
    /// The second's mean roll from the accelerometer, degrees.
    pub roll_deg: f64,
    /// The second's mean pitch from the accelerometer, degrees.
    pub pitch_deg: f64,
    /// The receiver's course over ground at the end of the second, degrees.
    pub course_deg: f64,
    /// The accuracy the receiver states for it, degrees (180 when
    /// stopped).
    pub course_accuracy_deg: f64,
    /// Speed at the end of the second, m/s.
    pub speed_mps: f64,
    /// The car's true heading at the end of the second, degrees.
    pub true_deg: f64,
    /// The car's mean true heading over the second, degrees: the heading
    /// the second's mean reading measured (in a turn at 20 deg/s it
    /// trails `true_deg` by 10 degrees).
    pub mean_true_deg: f64,
    /// How far the truth moved during the second, degrees (a turn's).
    pub turned_deg: f64,
    /// Whether a switched load was on during the second.
    pub load_on: bool,
    /// Whether the signature change has happened.
    pub changed: bool,
}

/// A drawn drive: its seconds in time order.
///
/// ```
/// use magcal::sim::{drive_draw, largest_gap_deg, DriveConfig, Route};
/// let drive = drive_draw(&DriveConfig::new(Route::Highway), 1);
/// let n = drive.samples.len();
/// // The highway's first half keeps to one direction.
/// let gap = largest_gap_deg(drive.samples[..n / 2].iter().map(|s| s.true_deg));
/// assert!(gap > 180.0);
/// assert!((0..n).any(|i| !drive.clean(i))); // a switched load was on
/// ```
#[derive(Debug, Clone)]
pub struct Drive {
    /// The configuration it was drawn from.
    pub config: DriveConfig,
    /// One reading a second.
    pub samples: Vec<DriveSample>,
    /// The second from which the signature change holds (`samples.len()`
    /// when it never happens).
    pub change_index: usize,
}

impl Drive {
    /// Whether the true field of sample `i` is the plain sensor's of its
    /// regime (no load on): what a fit that knows the truth would keep.
    pub fn clean(&self, i: usize) -> bool {
        !self.samples[i].load_on
    }
}

/// What the car does for a while: drive straight, turn, or stand.
#[derive(Debug, Clone, Copy)]
enum Leg {
    /// Drive `metres` at `speed` m/s, the heading wandering by up to
    /// `curve_deg` (a road's curves).
    Straight {
        metres: f64,
        speed: f64,
        curve_deg: f64,
    },
    /// Turn by `deg` (signed, right positive) at `speed` m/s and `rate`
    /// degrees a second.
    Turn { deg: f64, speed: f64, rate: f64 },
    /// Stand still for `seconds`.
    Stop { seconds: f64 },
}

/// The route's legs, enough for `minutes` of driving.
fn legs(route: Route, minutes: f64, rng: &mut Rng) -> Vec<Leg> {
    let mut legs = vec![];
    let seconds = minutes * 60.0;
    let mut planned = 0.0;
    let add = |legs: &mut Vec<Leg>, leg: Leg, planned: &mut f64| {
        *planned += match leg {
            Leg::Straight { metres, speed, .. } => metres / speed,
            Leg::Turn { deg, rate, .. } => deg.abs() / rate,
            Leg::Stop { seconds } => seconds,
        };
        legs.push(leg);
    };
    let side = |rng: &mut Rng| if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
    match route {
        Route::UrbanGrid => {
            while planned < seconds {
                let speed = rng.range(8.0, 14.0);
                let leg = Leg::Straight {
                    metres: rng.range(80.0, 300.0),
                    speed,
                    curve_deg: 2.0,
                };
                add(&mut legs, leg, &mut planned);
                if rng.uniform() < 0.3 {
                    add(
                        &mut legs,
                        Leg::Stop {
                            seconds: rng.range(5.0, 40.0),
                        },
                        &mut planned,
                    );
                }
                if rng.uniform() < 0.8 {
                    let turn = Leg::Turn {
                        deg: 90.0 * side(rng),
                        speed: rng.range(4.0, 7.0),
                        rate: rng.range(15.0, 25.0),
                    };
                    add(&mut legs, turn, &mut planned);
                }
            }
        }
        Route::Highway => {
            // Most of the drive within ~40 degrees of one direction.
            while planned < 0.85 * seconds {
                let leg = Leg::Straight {
                    metres: rng.range(2000.0, 6000.0),
                    speed: rng.range(27.0, 33.0),
                    curve_deg: 12.0,
                };
                add(&mut legs, leg, &mut planned);
            }
            // Into town: a few turns.
            while planned < seconds {
                let speed = rng.range(8.0, 14.0);
                let leg = Leg::Straight {
                    metres: rng.range(100.0, 400.0),
                    speed,
                    curve_deg: 2.0,
                };
                add(&mut legs, leg, &mut planned);
                let turn = Leg::Turn {
                    deg: 90.0 * side(rng),
                    speed: rng.range(4.0, 7.0),
                    rate: rng.range(15.0, 25.0),
                };
                add(&mut legs, turn, &mut planned);
            }
        }
        Route::Roundabouts => {
            while planned < seconds {
                let leg = Leg::Straight {
                    metres: rng.range(300.0, 900.0),
                    speed: rng.range(12.0, 20.0),
                    curve_deg: 5.0,
                };
                add(&mut legs, leg, &mut planned);
                // Right-hand traffic turns left round a roundabout (in the
                // body frame: counter-clockwise, negative), exits at a
                // quarter, half or three quarters.
                let exit = [90.0, 180.0, 270.0][rng.below(3)];
                let turn = Leg::Turn {
                    deg: -exit,
                    speed: rng.range(6.0, 8.0),
                    rate: rng.range(18.0, 26.0),
                };
                add(&mut legs, turn, &mut planned);
            }
        }
        Route::Commute => {
            let parts = [
                (Route::UrbanGrid, 0.25),
                (Route::Highway, 0.35),
                (Route::Roundabouts, 0.2),
                (Route::UrbanGrid, 0.2),
            ];
            legs.extend(parking(rng));
            for (part, share) in parts {
                legs.extend(self::legs(part, minutes * share, rng));
            }
            legs.extend(parking(rng));
        }
    }
    legs
}

/// Finding a space: slow, two or three tight turns, a stop.
fn parking(rng: &mut Rng) -> Vec<Leg> {
    let mut legs = vec![];
    for _ in 0..2 + rng.below(2) {
        legs.push(Leg::Straight {
            metres: rng.range(10.0, 40.0),
            speed: rng.range(1.5, 3.0),
            curve_deg: 1.0,
        });
        legs.push(Leg::Turn {
            deg: if rng.uniform() < 0.5 { 90.0 } else { -90.0 },
            speed: rng.range(1.5, 2.5),
            rate: rng.range(20.0, 30.0),
        });
    }
    legs.push(Leg::Stop {
        seconds: rng.range(20.0, 60.0),
    });
    legs
}

/// The car's state at each sensor sample: heading, speed, yaw rate
/// (degrees a second), forward acceleration (m/s^2).
#[derive(Debug, Clone, Copy)]
struct Motion {
    heading: f64,
    speed: f64,
    yaw_rate: f64,
    accel: f64,
}

/// Drives `legs` at `hz` samples a second for `seconds`, from `heading`;
/// speed changes between legs at most 2.5 m/s^2.
fn drive_legs(legs: &[Leg], hz: usize, seconds: usize, start: f64, rng: &mut Rng) -> Vec<Motion> {
    let dt = 1.0 / hz as f64;
    let total = seconds * hz;
    let mut out = Vec::with_capacity(total);
    let (mut heading, mut speed) = (start, 0.0f64);
    // The road's curves: a slow random walk of the heading about the leg's
    // direction, bounded by the leg's curve amplitude.
    let mut wander = 0.0f64;
    let mut leg_index = 0;
    let mut left = 0.0; // metres, degrees or seconds left of the leg
    let mut started = false;
    while out.len() < total {
        let leg = legs[leg_index % legs.len()];
        if !started {
            left = match leg {
                Leg::Straight { metres, .. } => metres,
                Leg::Turn { deg, .. } => deg.abs(),
                Leg::Stop { seconds } => seconds,
            };
            started = true;
        }
        let (target_speed, yaw_rate) = match leg {
            Leg::Straight {
                speed, curve_deg, ..
            } => {
                let step = rng.normal() * 0.05 * curve_deg * dt.sqrt() - 0.02 * wander * dt;
                let w = (wander + step).clamp(-curve_deg, curve_deg);
                let rate = (w - wander) / dt;
                wander = w;
                (speed, rate)
            }
            Leg::Turn { deg, speed, rate } => (speed, rate * deg.signum()),
            Leg::Stop { .. } => (0.0, 0.0),
        };
        let accel = (target_speed - speed).clamp(-2.5 * dt, 2.5 * dt) / dt;
        speed = (speed + accel * dt).max(0.0);
        // A car turns only while it rolls.
        let yaw_rate = if speed > 0.2 || matches!(leg, Leg::Straight { .. }) {
            yaw_rate
        } else {
            0.0
        };
        heading = wrap_360(heading + yaw_rate * dt);
        out.push(Motion {
            heading,
            speed,
            yaw_rate,
            accel,
        });
        left -= match leg {
            Leg::Straight { .. } => speed * dt,
            Leg::Turn { .. } => yaw_rate.abs() * dt,
            Leg::Stop { .. } => dt,
        };
        if left <= 0.0 {
            leg_index += 1;
            started = false;
            if matches!(leg, Leg::Turn { .. }) {
                wander = 0.0;
            }
        }
    }
    out
}

/// The sensor a drive draws ([`Sensor`]: Earth field, soft and hard
/// iron) and the phone's mount.
struct Phone {
    sensor: Sensor,
    mount_roll: f64,
    mount_pitch: f64,
    mount_yaw: f64,
}

impl Phone {
    /// The body-frame reading at the car's `heading` and the phone's
    /// `roll` and `pitch` (degrees), with `extra` added to the field
    /// before the soft iron and `hard` after it.
    fn reading(
        &self,
        heading: f64,
        roll: f64,
        pitch: f64,
        extra: [f64; 3],
        hard: [f64; 3],
    ) -> [f64; 3] {
        let m = self
            .sensor
            .reading(heading + self.mount_yaw, roll, pitch, extra);
        [m[0] + hard[0], m[1] + hard[1], m[2] + hard[2]]
    }
}

/// A field that is `field` while on, switched at random: on for 30 to 300
/// s, off for 60 to 600 s.
struct Load {
    field: [f64; 3],
    on: bool,
    left_s: f64,
}

/// Standard gravity, m/s^2.
const G: f64 = 9.81;

/// Draws a drive on `cfg.route`, reproducibly from `seed`.
pub fn drive_draw(cfg: &DriveConfig, seed: u64) -> Drive {
    let mut rng = Rng::new(seed);
    let seconds = (cfg.minutes * 60.0).round().max(1.0) as usize;
    let hz = cfg.sensor_hz.max(1);
    let dec = rng.range(-15.0, 15.0).to_radians();
    let dip = rng.range(55.0, 70.0).to_radians();
    let mut soft = [[0.0; 3]; 3];
    for (r, row) in soft.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            *x = f64::from(u8::from(r == c)) + rng.range(-cfg.soft_iron, cfg.soft_iron);
        }
    }
    let ratio = rng.range(cfg.hard_iron_ratio.0, cfg.hard_iron_ratio.1);
    let beta = rng.range(0.0, std::f64::consts::TAU);
    let signed = |rng: &mut Rng, (lo, hi): (f64, f64)| {
        rng.range(lo, hi) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 }
    };
    let phone = Phone {
        sensor: Sensor {
            n: [dec.cos(), dec.sin(), dip.tan()],
            soft,
            hard: [
                ratio * beta.cos(),
                ratio * beta.sin(),
                rng.range(-0.5, 0.5) * ratio,
            ],
        },
        mount_roll: signed(&mut rng, cfg.mount_tilt_deg),
        mount_pitch: signed(&mut rng, cfg.mount_tilt_deg),
        mount_yaw: rng.range(-10.0, 10.0),
    };
    let mut loads: Vec<Load> = (0..cfg.switched_loads)
        .map(|_| {
            let (m, a, e) = (
                rng.range(0.3, 1.0) * cfg.load_field_max,
                rng.range(0.0, 6.3),
                rng.range(-0.8, 0.8),
            );
            Load {
                field: [m * e.cos() * a.cos(), m * e.cos() * a.sin(), m * e.sin()],
                on: false,
                left_s: rng.range(60.0, 600.0),
            }
        })
        .collect();
    let change = {
        let (m, a, e) = (
            rng.range(0.5, 1.0) * cfg.change_max,
            rng.range(0.0, 6.3),
            rng.range(-0.5, 0.5),
        );
        [m * e.cos() * a.cos(), m * e.cos() * a.sin(), m * e.sin()]
    };
    let change_index = if cfg.change_at <= 1.0 {
        ((cfg.change_at * seconds as f64) as usize).min(seconds)
    } else {
        seconds
    };

    let legs = legs(cfg.route, cfg.minutes, &mut rng);
    let start = rng.range(0.0, 360.0);
    let motion = drive_legs(&legs, hz, seconds, start, &mut rng);

    // The road's grade, a slow random walk within +-4 degrees.
    let mut grade = 0.0f64;
    let mut samples = Vec::with_capacity(seconds);
    // The receiver's filtered velocity direction: a first-order lag of the
    // heading, in vector form so that it turns the short way.
    let (mut vn, mut ve) = (0.0f64, 0.0f64);
    let lag = cfg.course_lag_s.max(1e-3);
    for s in 0..seconds {
        let changed = s >= change_index;
        let hard = if changed { change } else { [0.0; 3] };
        for load in loads.iter_mut() {
            load.left_s -= 1.0;
            if load.left_s <= 0.0 {
                load.on = !load.on;
                load.left_s = if load.on {
                    rng.range(30.0, 300.0)
                } else {
                    rng.range(60.0, 600.0)
                };
            }
        }
        let mut extra = [0.0; 3];
        for load in loads.iter().filter(|l| l.on) {
            for (e, f) in extra.iter_mut().zip(load.field) {
                *e += f;
            }
        }
        let (mut mag, mut roll_sum, mut pitch_sum) = ([0.0; 3], 0.0, 0.0);
        let mut heading_sum = [0.0f64; 2];
        let first = motion[s * hz].heading;
        for k in 0..hz {
            let m = motion[s * hz + k];
            grade = (grade + 0.05 * rng.normal() / hz as f64).clamp(-4.0, 4.0);
            // The body rolls out of a turn by about a degree per m/s^2 of
            // lateral acceleration; the accelerometer reads that
            // acceleration as tilt (atan(a / g)) on top.
            let lateral = m.speed * m.yaw_rate.to_radians();
            let body_roll = -lateral;
            let roll = phone.mount_roll + body_roll;
            let pitch = phone.mount_pitch + grade - 0.3 * m.accel;
            let reading = phone.reading(m.heading, roll, pitch, extra, hard);
            for (acc, x) in mag.iter_mut().zip(reading) {
                *acc += x + cfg.noise_sd * rng.normal();
            }
            roll_sum += roll + (lateral / G).atan().to_degrees() + 0.3 * rng.normal();
            pitch_sum += pitch + (m.accel / G).atan().to_degrees() + 0.3 * rng.normal();
            let h = m.heading.to_radians();
            heading_sum[0] += h.cos();
            heading_sum[1] += h.sin();
            // The receiver's velocity filter.
            let a = 1.0 - (-1.0 / (hz as f64 * lag)).exp();
            vn += a * (m.speed * h.cos() - vn);
            ve += a * (m.speed * h.sin() - ve);
        }
        let last = motion[s * hz + hz - 1];
        let speed = last.speed;
        let filtered = (vn * vn + ve * ve).sqrt();
        let (course, accuracy) = if speed < STOPPED_MPS || filtered < STOPPED_MPS {
            (rng.range(0.0, 360.0), 180.0)
        } else {
            let sd = (cfg.course_noise_mps / speed).max(cfg.course_noise_floor_deg);
            (
                wrap_360(ve.atan2(vn).to_degrees() + sd * rng.normal()),
                sd.min(180.0),
            )
        };
        let inv = 1.0 / hz as f64;
        samples.push(DriveSample {
            time_s: (s + 1) as f64,
            mag: mag.map(|x| x * inv),
            roll_deg: roll_sum * inv,
            pitch_deg: pitch_sum * inv,
            course_deg: course,
            course_accuracy_deg: accuracy,
            speed_mps: speed,
            true_deg: last.heading,
            mean_true_deg: wrap_360(heading_sum[1].atan2(heading_sum[0]).to_degrees()),
            turned_deg: wrap_180(last.heading - first).abs(),
            load_on: loads.iter().any(|l| l.on) && extra.iter().any(|&x| x != 0.0),
            changed,
        });
    }
    Drive {
        config: cfg.clone(),
        samples,
        change_index,
    }
}

/// The stretch of the circle, degrees, that `headings_deg` leave
/// uncovered at its widest.
pub fn largest_gap_deg(headings_deg: impl IntoIterator<Item = f64>) -> f64 {
    crate::coverage::largest_gap_deg(headings_deg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn routes_cover_what_real_drives_cover() {
        for route in Route::all() {
            let d = drive_draw(&DriveConfig::new(route), 7);
            let n = d.samples.len();
            assert_eq!(n as f64, d.config.minutes * 60.0);
            let first_half = largest_gap_deg(d.samples[..n / 2].iter().map(|s| s.true_deg));
            let moving = d.samples.iter().filter(|s| s.speed_mps > 2.0).count();
            assert!(moving * 10 > n * 7, "{route:?}: moving {moving} of {n}");
            match route {
                // The highway's first half keeps to one direction.
                Route::Highway => assert!(first_half > 160.0, "{route:?}: {first_half}"),
                Route::UrbanGrid | Route::Roundabouts | Route::Commute => {
                    assert!(first_half < 90.0, "{route:?}: {first_half}")
                }
            }
            // Ten-minute windows cover part of the circle, turns are short.
            let turning = d.samples.iter().filter(|s| s.turned_deg > 5.0).count();
            assert!(turning * 5 < n, "{route:?}: turning {turning} of {n}");
        }
    }

    #[test]
    fn the_course_lags_in_turns_and_is_noise_when_stopped() {
        let d = drive_draw(&DriveConfig::new(Route::UrbanGrid), 3);
        let (mut turn_err, mut turns) = (0.0, 0);
        let (mut straight_err, mut straights) = (0.0, 0);
        for s in d.samples.iter().filter(|s| s.speed_mps > 3.0) {
            let e = wrap_180(s.course_deg - s.true_deg).powi(2);
            if s.turned_deg > 10.0 {
                turn_err += e;
                turns += 1;
            } else if s.turned_deg < 1.0 {
                straight_err += e;
                straights += 1;
            }
        }
        let (turn_rms, straight_rms) = (
            (turn_err / turns as f64).sqrt(),
            (straight_err / straights as f64).sqrt(),
        );
        assert!(
            turn_rms > 5.0 && straight_rms < 2.0,
            "{turn_rms} {straight_rms}"
        );
        assert!(d
            .samples
            .iter()
            .filter(|s| s.speed_mps < STOPPED_MPS)
            .all(|s| s.course_accuracy_deg == 180.0));
    }
}
