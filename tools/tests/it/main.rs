//! The `tools` integration tests, one test binary: deploy and firmware images
//! through the real `fwimage` and `tools` binaries, `linkdump` as a program and
//! as a library.

mod deploy;
mod linkdump_cli;
mod linkdump_lib;
mod shell_assets;
