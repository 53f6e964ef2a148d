//! A MEMMAE-only image, for its flash and RAM: `new` and a fixed-rate
//! `step` on data read from memory, nothing printed, errors counted. Its
//! sizes are what a flight image pays for the FDD function (the vector
//! table and the runtime's start-up code included).

#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut, read_volatile, write_volatile};

use cortex_m_rt::entry;
use memmae::estimators::{Memmae3, MemmaeConfig};
use memmae::models::Spacecraft;
use nalgebra::{SVector, Vector3};
use panic_halt as _;

/// Where the flight software would put this cycle's sensor data and commands.
static mut INPUT: [f64; 10] = [0.0; 10];
/// What the FDD function hands on: the fault mode, and a count of refusals.
static mut OUTPUT: [u32; 2] = [0; 2];

#[entry]
fn main() -> ! {
    let Ok(mut fdd) = Memmae3::new(Spacecraft::reference(), MemmaeConfig::default()) else {
        loop {
            cortex_m::asm::wfi();
        }
    };
    let mut k = 0u32;
    loop {
        // SAFETY: a single thread; the statics stand for shared memory
        let x = unsafe { read_volatile(addr_of!(INPUT)) };
        let t = f64::from(k) * 0.1;
        let result = fdd.step(
            t,
            &Vector3::new(x[1], x[2], x[3]),
            &SVector::from([x[4], x[5], x[6]]),
            &SVector::from([x[7], x[8], x[9]]),
        );
        // SAFETY: as above
        unsafe {
            let out = addr_of_mut!(OUTPUT);
            match result {
                Ok(r) => write_volatile(&mut (*out)[0], r.mode),
                Err(_) => write_volatile(&mut (*out)[1], (*out)[1] + 1),
            }
        }
        k = k.wrapping_add(1);
    }
}
