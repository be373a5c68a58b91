//! The command line: what `run`, `check`, `render`, `sweep` and `bench`
//! write, every refused input with its exit code and message, `--set`,
//! and the reliability cases (hostile input, faults, lost sight, output
//! safety, long runs). The rendered cases need a GPU adapter (llvmpipe on
//! a machine without one); under `CI=true` a missing adapter fails.

#[path = "../common/mod.rs"]
mod common;

mod commands;
mod docs;
mod lens;
mod outputs;
mod overrides;
mod reliability;
mod render_cli;
mod sweep;
