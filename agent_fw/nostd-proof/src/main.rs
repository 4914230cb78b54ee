//! The no_std proof: a freestanding binary that links the firmware core.
//!
//! If any dependency of `shared_msgs` or `agent_fw` pulls in `std`, this fails to
//! build with E0152 (duplicate lang item `panic_impl`); if one pulls in `alloc`, it
//! fails with "no global memory allocator found". Build it with `cargo nostd-proof`.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// The prebuilt libcore references this symbol even with `panic = "abort"`.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let n = core::hint::black_box(shared_msgs::PROTOCOL_VERSION as u32)
        + core::hint::black_box(agent_fw::FIRMWARE_CORE_ID as u32);
    core::hint::black_box(n);
    loop {}
}
