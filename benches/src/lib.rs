//! Nothing: the benches are in `benches/` (see `Cargo.toml`).
