//! The grid keys a claim reads (a study's `[grid]` names them): their own
//! module, so that claims and studies both use them and neither imports the other.

/// A grid key the report's claims read; only the constants of [`key`](mod@key) exist.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct GridKey(&'static str);

impl GridKey {
    /// Its name in a study's `[grid]` (a scenario key, or `model` for variants).
    pub const fn name(self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for GridKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

/// The grid keys the report's claims read.
pub mod key {
    use super::GridKey;
    /// The modality.
    pub const MODALITY: GridKey = GridKey("modality");
    /// The radio range.
    pub const COMM_RANGE: GridKey = GridKey("comm_range");
    /// t_m.
    pub const BUFFER_TTL: GridKey = GridKey("buffer_ttl");
    /// Targets per colour (the opportunities to learn).
    pub const TARGETS_EACH: GridKey = GridKey("targets.each");
    /// A sensitivity study's variant.
    pub const MODEL: GridKey = GridKey("model");
    /// The trust model.
    pub const TRUST: GridKey = GridKey("model.trust");
    /// How many robots lie (the trust study's liar group).
    pub const LIARS: GridKey = GridKey("robots.group.liars.count");
}
