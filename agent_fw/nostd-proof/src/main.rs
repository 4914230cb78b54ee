//! The no_std proof: a freestanding binary that links the firmware core.
//!
//! If any dependency of `shared_msgs` or `agent_fw` pulls in `std`, this fails to
//! build with E0152 (duplicate lang item `panic_impl`); if one pulls in `alloc`, it
//! fails with "no global memory allocator found". Build it with `cargo nostd-proof`.
#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use core::panic::PanicInfo;

use agent_fw::agent::{Agent, AgentConfig, SensorInputs};
use agent_fw::perception::gps::UartGps;
use shared_msgs::frame::LinkKey;
use shared_msgs::nvstore::RamStore;
use shared_msgs::{AgentId, GeoPoint, NodeId, VehicleClass};

/// A small agent (32 x 32 grid, 16 x 8 MPPI batch): enough to link every piece.
type ProofAgent = Agent<32, 32, 16, 8>;

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}

/// The prebuilt libcore references this symbol even with `panic = "abort"`.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// A UART that hands over a fixed byte string (the proof's stand-in for a HAL's).
struct BytesUart(core::slice::Iter<'static, u8>);

impl embedded_hal_nb::serial::ErrorType for BytesUart {
    type Error = embedded_hal_nb::serial::ErrorKind;
}

impl embedded_hal_nb::serial::Read<u8> for BytesUart {
    fn read(&mut self) -> nb::Result<u8, Self::Error> {
        self.0.next().copied().ok_or(nb::Error::WouldBlock)
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let n = core::hint::black_box(shared_msgs::PROTOCOL_VERSION as u32)
        + core::hint::black_box(agent_fw::FIRMWARE_CORE_ID as u32);
    core::hint::black_box(n);
    // Boot the whole sans-IO agent and step it once, so the executor, estimator,
    // GPS parser, navigation stack and link session are all really linked.
    let mut nv = RamStore::new();
    let cfg = AgentConfig::new(
        AgentId(1),
        VehicleClass::Scout,
        GeoPoint::from_degrees(42.36, -71.09),
        NodeId(0),
    );
    let mut slot = MaybeUninit::<ProofAgent>::uninit();
    if let Ok(agent) =
        ProofAgent::new_in(&mut slot, cfg, LinkKey::new([0; 32]), [0; 32], &mut nv, 0)
    {
        // The GPS bytes come through the UART driver (embedded-hal-nb), as on a board.
        let mut uart = UartGps::new(BytesUart(
            core::hint::black_box(
                b"$GPGGA,000000.00,4221.6000,N,07105.4000,W,1,08,0.9,10.0,M,0.0,M,,*00\r\n",
            )
            .iter(),
        ));
        let gps = uart.poll().unwrap_or(&[]);
        let act = agent.step(
            1,
            &SensorInputs {
                gps_bytes: gps,
                ..SensorInputs::default()
            },
        );
        core::hint::black_box(&act);
        let mut frame = [0u8; shared_msgs::limits::MAX_WIRE_FRAME];
        while let Some(len) = agent.poll_transmit(1, &mut frame) {
            core::hint::black_box(len);
        }
        agent.handle_link_bytes(2, core::hint::black_box(&frame));
        core::hint::black_box(agent.poll_timeout());
    }
    loop {}
}
