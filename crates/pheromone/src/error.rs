//! The crate's one error type: every way user input can be rejected, each with a message
//! that names the parameter and the allowed range.

use thiserror::Error;

/// Everything that can go wrong when building or updating a pheromone field.
///
/// No function of this crate panics on user input; it returns one of these instead.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PheromoneError {
    /// A zone graph needs at least one zone.
    #[error("zone graph: no zones declared; at least one zone is required")]
    NoZones,

    /// More zones than a `u32` id can name.
    #[error("zone graph: {count} zones declared; at most {max} are allowed", max = u32::MAX)]
    TooManyZones {
        /// Number of zones requested.
        count: usize,
    },

    /// Two zones carry the same label.
    #[error(
        "zone graph: label `{label}` is used by zones {first} and {second}; labels must be unique"
    )]
    DuplicateLabel {
        /// The repeated label.
        label: String,
        /// Id of the first zone carrying it.
        first: u32,
        /// Id of the second zone carrying it.
        second: u32,
    },

    /// A zone reference (edge end, perception entry, deposit) names no zone of the graph.
    #[error("{context}: zone {zone} does not exist; valid zone ids are 0..{n_zones}")]
    UnknownZone {
        /// Where the reference was found.
        context: String,
        /// The id that was given.
        zone: u64,
        /// Number of zones in the graph.
        n_zones: usize,
    },

    /// A zone label that no zone carries.
    #[error("{context}: no zone is labelled `{label}`")]
    UnknownLabel {
        /// Where the reference was found.
        context: String,
        /// The label that was given.
        label: String,
    },

    /// An edge from a zone to itself.
    #[error("zone graph: edge {zone} -> {zone} is a self-loop; a zone cannot influence itself")]
    SelfLoop {
        /// The zone at both ends.
        zone: u32,
    },

    /// The same directed edge declared twice.
    #[error("zone graph: edge {influencer} -> {affected} is declared more than once")]
    DuplicateEdge {
        /// Influencing zone.
        influencer: u32,
        /// Affected zone.
        affected: u32,
    },

    /// A factor (evaporation `j`, diffusion `k`, pad value, ...) outside its range.
    #[error("{name} = {value} is outside the allowed range [{min}, {max}]")]
    OutOfRange {
        /// Name of the parameter.
        name: String,
        /// The value that was given.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },

    /// `update_every` must be at least 1.
    #[error("update_every = 0 is not allowed; it must be an integer >= 1 (1 = update every step)")]
    ZeroUpdateEvery,

    /// A feature whose bounds are not `min < max` (or not finite).
    #[error(
        "feature `{name}`: bounds min = {min}, max = {max} are invalid; both must be finite with min < max"
    )]
    FeatureBounds {
        /// Feature name.
        name: String,
        /// Declared minimum.
        min: f32,
        /// Declared maximum.
        max: f32,
    },

    /// A feature set needs at least one feature.
    #[error("feature set: no features declared; at least one feature is required")]
    NoFeatures,

    /// A NaN where a number was required.
    #[error("{what} at index {index} is NaN")]
    NaN {
        /// What the number was.
        what: &'static str,
        /// Its position in the input.
        index: usize,
    },

    /// A negative value given to a metric that needs non-negative values.
    #[error("{what} at index {index} is {value}; values must be non-negative")]
    Negative {
        /// What the number was.
        what: &'static str,
        /// Its position in the input.
        index: usize,
        /// The offending value.
        value: f64,
    },

    /// Two slices (or a slice and a declared size) disagree in length.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// Which input.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },

    /// A perception table with zero width.
    #[error("perception: width = 0; each zone must perceive at least one value")]
    ZeroWidth,

    /// Two perception rows declared for the same zone.
    #[error("perception: zone {zone} has more than one row; declare each zone at most once")]
    DuplicateRow {
        /// The zone declared twice.
        zone: u32,
    },

    /// A perception row longer than the declared width.
    #[error("perception: zone {zone} lists {got} perceived zones but width is {width}")]
    RowTooLong {
        /// The zone whose row is too long.
        zone: u32,
        /// Entries given.
        got: usize,
        /// Declared width.
        width: usize,
    },
}

/// Result alias for this crate.
pub type Result<T, E = PheromoneError> = std::result::Result<T, E>;

/// Check `value` lies in `[min, max]` (NaN fails), naming it in the error.
pub(crate) fn check_range(name: &str, value: f32, min: f32, max: f32) -> Result<()> {
    if value >= min && value <= max {
        Ok(())
    } else {
        // Through the f32's shortest decimal, so that the message shows `-0.1` as written,
        // not the `-0.10000000149011612` a plain widening prints.
        let shown = |x: f32| x.to_string().parse().unwrap_or(f64::from(x));
        Err(PheromoneError::OutOfRange {
            name: name.to_string(),
            value: shown(value),
            min: shown(min),
            max: shown(max),
        })
    }
}
