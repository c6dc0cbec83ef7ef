//! Vehicle parameter sets.

/// Physical parameters of a quadrotor and the input bounds the controller uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    /// Short name (used in configuration files and summaries).
    pub name: &'static str,
    /// Mass in kg.
    pub mass_kg: f64,
    /// Principal moments of inertia in kg m^2 (x, y, z).
    pub inertia_kg_m2: [f64; 3],
    /// Distance from the centre to each motor in m.
    pub arm_m: f64,
    /// Yaw torque per unit thrust of one propeller in m.
    pub thrust_to_torque_m: f64,
    /// Lower bound on total thrust in N.
    pub thrust_min_n: f64,
    /// Upper bound on total thrust in N.
    pub thrust_max_n: f64,
    /// Bound on each body rate in rad/s (symmetric).
    pub rate_max_rad_s: f64,
    /// Gravitational acceleration in m/s^2.
    pub gravity_m_s2: f64,
}

/// 4 pi rad/s, the paper's body-rate bound.
pub const RATE_MAX_PAPER: f64 = 4.0 * core::f64::consts::PI;

impl Vehicle {
    /// The reference problem of the benchmark: 27 g, `0 <= T <= 0.6 N`, `|w| <= 4 pi rad/s`,
    /// g = 9.81. Inertia and geometry are those of the bare Crazyflie 2.1 (unused by the rate model).
    pub const REFERENCE: Vehicle = Vehicle {
        name: "reference",
        mass_kg: 0.027,
        inertia_kg_m2: [1.66e-5, 1.67e-5, 2.93e-5],
        arm_m: 0.046,
        thrust_to_torque_m: 0.006993,
        thrust_min_n: 0.0,
        thrust_max_n: 0.6,
        rate_max_rad_s: RATE_MAX_PAPER,
        gravity_m_s2: 9.81,
    };

    /// Crazyflie 2.1 without decks: 27 g, Foerster's diagonal inertia, 46 mm arm, thrust capped at
    /// the firmware's 4 x 0.12 N.
    pub const CF21_BARE: Vehicle = Vehicle {
        name: "cf21",
        mass_kg: 0.027,
        inertia_kg_m2: [1.66e-5, 1.67e-5, 2.93e-5],
        arm_m: 0.046,
        thrust_to_torque_m: 0.006993,
        thrust_min_n: 0.0,
        thrust_max_n: 0.48,
        rate_max_rad_s: RATE_MAX_PAPER,
        gravity_m_s2: 9.81,
    };

    /// The paper's table: 42 g (with decks), Jx = Jy = 1.6571e-5, Jz = 2.92e-5 kg m^2, 92 mm
    /// prop-to-prop (46 mm arm). The paper gives no thrust limit; the reference problem's 0.6 N
    /// (about Bitcraze's measured 0.57 N peak) is used.
    pub const PAPER_42G: Vehicle = Vehicle {
        name: "paper",
        mass_kg: 0.042,
        inertia_kg_m2: [1.6571e-5, 1.6571e-5, 2.92e-5],
        arm_m: 0.046,
        thrust_to_torque_m: 0.006993,
        thrust_min_n: 0.0,
        thrust_max_n: 0.6,
        rate_max_rad_s: RATE_MAX_PAPER,
        gravity_m_s2: 9.81,
    };

    /// Every named set.
    pub const ALL: [Vehicle; 3] = [Vehicle::REFERENCE, Vehicle::CF21_BARE, Vehicle::PAPER_42G];

    /// Looks a set up by name.
    pub fn by_name(name: &str) -> Option<Vehicle> {
        Self::ALL.iter().copied().find(|v| v.name == name)
    }

    /// Hover thrust `m g` in N.
    pub fn hover_thrust_n(&self) -> f64 {
        self.mass_kg * self.gravity_m_s2
    }
}
