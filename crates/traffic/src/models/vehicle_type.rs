//! A vehicle type's parameters as the models read them (SUMO's `MSVehicleType` with its
//! car-following parameters), one packed record per vehicle: the simulator keeps them
//! in its vehicle store, the models borrow them.

/// The static parameters of one vehicle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TypeParams {
    /// Length (m).
    pub length: f64,
    /// Minimum gap to the leader (m).
    pub min_gap: f64,
    /// Maximum speed (m/s).
    pub vmax: f64,
    /// Maximum acceleration (m/s²).
    pub accel: f64,
    /// Comfortable deceleration (m/s²).
    pub decel: f64,
    /// `1 / decel`.
    pub inv_decel: f64,
    /// Reaction time τ (s).
    pub tau: f64,
    /// Krauss dawdling σ.
    pub sigma: f64,
}
