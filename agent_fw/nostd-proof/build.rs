//! Link arguments for the freestanding proof binary: no C runtime start files,
//! and libc only for `memcpy`/`memset` (rustc passes `-nodefaultlibs`).
fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-lc");
}
