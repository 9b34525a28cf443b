//! One module per subcommand.

mod batch;
pub(crate) mod bench;
mod bench_editor;
mod bench_robot;
pub(crate) mod convert;
pub(crate) mod demo;
pub(crate) mod edit;
pub(crate) mod example;
pub(crate) mod export;
mod humanoid_arg;
pub(crate) mod info;
pub(crate) mod morph;
mod output;
pub(crate) mod positions;
pub(crate) mod quality;
pub(crate) mod render;
pub(crate) mod retarget;
pub(crate) mod robot;
pub(crate) mod serve;
pub(crate) mod terrain;
pub(crate) mod transition;
