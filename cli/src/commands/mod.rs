//! One module per subcommand.

pub(crate) mod bench;
pub(crate) mod convert;
pub(crate) mod example;
pub(crate) mod info;
mod output;
pub(crate) mod positions;
