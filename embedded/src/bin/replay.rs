//! Replays the detection scenario's first 60 s through MEMMAE on the
//! Cortex-M4F, on the reference triad and on the 4-wheel pyramid (and on
//! the triad without the reported `κ, β`, `report_estimate = 0`), and 60 s
//! of the pyramid with a Coulomb fault on a wheel crossing zero speed (the
//! cause filters' stiff path), and
//! prints over semihosting the same event lines and checksums as the host
//! example (`cargo run --release --example replay` in the repository
//! root), then what each step cost: guest instructions (QEMU `-icount`,
//! counted by SysTick and calibrated on a block of `nop`s), the state size
//! and the stack's high-water mark during the replay (state included).

#![no_std]
#![no_main]

use core::mem::size_of;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use memmae::estimators::{Event, EventKind, Memmae, MemmaeConfig, BANK_SIZE};
use memmae::models::Spacecraft;
use memmae::replay::{row, rows, Checksum, EventLine};
use panic_halt as _;

static SNIPPET3: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/snippet3.bin"));
static SNIPPET4: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/snippet4.bin"));
static SNIPPET4C: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/snippet4c.bin"));

const PAINT: u32 = 0xDEAD_BEEF;

extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

/// Paints the free RAM below the stack pointer, for the high-water mark.
#[inline(never)]
fn paint_stack() {
    paint_below(cortex_m::register::msp::read() as usize - 256);
}

/// Paints the free RAM from the end of `.bss` up to `sp`.
#[inline(never)]
fn paint_below(sp: usize) {
    let bottom = core::ptr::addr_of_mut!(__sheap);
    let mut p = bottom;
    while (p as usize) < sp {
        // SAFETY: between the end of .bss and below the live stack: unused RAM
        unsafe {
            p.write_volatile(PAINT);
            p = p.add(1);
        }
    }
}

/// Bytes of stack used since the last paint: from the top down to the
/// lowest overwritten word.
#[inline(never)]
fn stack_high_water() -> usize {
    core::ptr::addr_of!(_stack_start) as usize - lowest_touched()
}

/// The lowest address written since the last paint.
fn lowest_touched() -> usize {
    let mut p = core::ptr::addr_of_mut!(__sheap) as *const u32;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    // SAFETY: reads RAM between the end of .bss and the top of the stack
    unsafe {
        while (p as usize) < top && p.read_volatile() == PAINT {
            p = p.add(1);
        }
    }
    p as usize
}

/// SysTick counts down from 2^24 - 1 at the core clock.
fn ticks_since(syst: &SYST, start: u32) -> u32 {
    let _ = syst;
    start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
}

/// Guest instructions per 1000 SysTick ticks, from a block of exactly one
/// million `nop`s (plus 3 loop instructions per 1000).
fn calibrate(syst: &SYST) -> u64 {
    let start = SYST::get_current();
    for _ in 0..1000 {
        // SAFETY: 1000 nops, no memory or register effect
        unsafe { core::arch::asm!(".rept 1000", "nop", ".endr", options(nomem, nostack)) };
    }
    let ticks = u64::from(ticks_since(syst, start));
    1_003_000 * 1000 / ticks.max(1)
}

#[derive(Clone, Copy, Default)]
struct Cost {
    steps: u64,
    ticks: u64,
    max: u32,
}

impl Cost {
    fn add(&mut self, ticks: u32) {
        self.steps += 1;
        self.ticks += u64::from(ticks);
        self.max = self.max.max(ticks);
    }
}

/// Events kept during a replay (printed after it, so that printing is not
/// on the stack the replay measures).
const MAX_EVENTS: usize = 64;

struct Outcome {
    checksum: u64,
    steps: usize,
    events: [(f64, Event); MAX_EVENTS],
    event_count: usize,
    /// By the number of cause banks that ran in the step (0, 1, 2), and
    /// the steps that start a bank.
    cost: [Cost; 4],
    state_bytes: usize,
    /// Stack below the caller's frame used by `step` (its own frames and
    /// callees), bytes.
    step_stack: usize,
    refused: bool,
}

/// One replay, with the diagnoser on this function's stack frame.
#[inline(never)]
fn replay<const N: usize, const SS: usize, const OS: usize>(
    snippet: &[u8],
    sc: Spacecraft<N>,
    cfg: MemmaeConfig,
    syst: &SYST,
) -> Outcome {
    let blank = Event {
        wheel: 0,
        kind: EventKind::Flagged,
        probability: f64::NAN,
        estimate: f64::NAN,
        estimate_std: f64::NAN,
    };
    let mut out = Outcome {
        checksum: 0,
        steps: rows(snippet, N),
        events: [(0.0, blank); MAX_EVENTS],
        event_count: 0,
        cost: [Cost::default(); 4],
        state_bytes: size_of::<Memmae<N, SS, OS>>(),
        step_stack: 0,
        refused: false,
    };
    let Ok(mut fdd) = Memmae::<N, SS, OS>::new(sc, cfg) else {
        out.refused = true;
        return out;
    };
    let mut sum = Checksum::new();
    let sp = cortex_m::register::msp::read() as usize - 64;
    paint_below(sp);
    for k in 0..out.steps {
        let (t, gyro, speeds, cmds) = row::<N>(snippet, k);
        let start = SYST::get_current();
        let Ok(report) = fdd.step(t, &gyro, &speeds, &cmds) else {
            out.refused = true;
            return out;
        };
        let ticks = ticks_since(syst, start);
        sum.report(report);
        // by the banks that ran in the step (a wheel that clears in a step
        // ran its bank first: that step is not a nominal one)
        let banks = report.ekf_steps as usize / BANK_SIZE;
        let class = if report.wheels().iter().any(|w| w.flagged_now) {
            3
        } else {
            banks.min(2)
        };
        out.cost[class].add(ticks);
        for e in report.events() {
            if out.event_count < MAX_EVENTS {
                out.events[out.event_count] = (t, *e);
                out.event_count += 1;
            }
        }
    }
    out.step_stack = sp - lowest_touched();
    out.checksum = sum.value();
    out
}

fn report(name: &str, out: &Outcome, stack: usize, per_kilotick: u64) {
    hprintln!("replay {}", name);
    for (t, e) in &out.events[..out.event_count] {
        hprintln!("{}", EventLine { t: *t, event: e });
    }
    hprintln!("steps {}", out.steps);
    hprintln!("checksum {:016x}", out.checksum);
    let instructions = |ticks: u64| ticks * per_kilotick / 1000;
    for (k, class) in ["nominal", "one_flagged", "two_flagged", "bank_start"]
        .iter()
        .enumerate()
    {
        let c = out.cost[k];
        if c.steps > 0 {
            hprintln!(
                "cost {} {} steps {} mean {} max {} instructions",
                name,
                class,
                c.steps,
                instructions(c.ticks / c.steps),
                instructions(u64::from(c.max))
            );
        }
    }
    hprintln!(
        "memory {} state {} bytes, step stack {} bytes, this replay's whole stack {} bytes",
        name,
        out.state_bytes,
        out.step_stack,
        stack
    );
}

#[entry]
fn main() -> ! {
    let Some(mut p) = cortex_m::Peripherals::take() else {
        exit(debug::EXIT_FAILURE)
    };
    p.SYST.set_clock_source(SystClkSource::Core);
    p.SYST.set_reload(0x00FF_FFFF);
    p.SYST.clear_current();
    p.SYST.enable_counter();
    let per_kilotick = calibrate(&p.SYST);
    hprintln!("calibration {} instructions per 1000 ticks", per_kilotick);
    hprintln!(
        "calibration f64 routines: {}",
        env!("MEMMAE_SOFTFLOAT_ROUTINES")
    );

    let default = MemmaeConfig::default();
    let syst = &p.SYST;
    let (three, stack3) =
        measured(|| replay::<3, 7, 6>(SNIPPET3, Spacecraft::reference(), default, syst));
    let (four, stack4) =
        measured(|| replay::<4, 8, 7>(SNIPPET4, Spacecraft::pyramid4(), default, syst));
    // a flight build's choice: no reported kappa, beta estimate
    let mut lean = default;
    lean.detector.report_estimate = false;
    let (three_lean, stack3_lean) =
        measured(|| replay::<3, 7, 6>(SNIPPET3, Spacecraft::reference(), lean, syst));
    // a Coulomb fault on a wheel crossing zero speed: the stiff path
    let (coulomb, stack4c) =
        measured(|| replay::<4, 8, 7>(SNIPPET4C, Spacecraft::pyramid4(), default, syst));
    if three.refused || four.refused || three_lean.refused || coulomb.refused {
        hprintln!("error: the core refused a configuration or a sample");
        exit(debug::EXIT_FAILURE)
    }
    report("reference", &three, stack3, per_kilotick);
    report("pyramid4", &four, stack4, per_kilotick);
    report("reference_lean", &three_lean, stack3_lean, per_kilotick);
    report("pyramid4_coulomb", &coulomb, stack4c, per_kilotick);
    exit(debug::EXIT_SUCCESS)
}

/// A replay on a freshly painted stack, and the stack's high-water mark
/// after it.
#[inline(always)]
fn measured(run: impl FnOnce() -> Outcome) -> (Outcome, usize) {
    paint_stack();
    let out = run();
    (out, stack_high_water())
}

/// Ends the emulation with `status` (semihosting), halting if it goes on.
fn exit(status: debug::ExitStatus) -> ! {
    debug::exit(status);
    loop {
        cortex_m::asm::wfi();
    }
}
