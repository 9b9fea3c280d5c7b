//! A counting allocator: the fleet binary's global allocator, so that a test
//! can check that the arena's and the agents' step loops allocate nothing.
//!
//! It counts the allocations of each thread (a thread-local counter; the
//! step loops run on their process's main thread) and otherwise is the
//! system allocator. With `FLEET_COUNT_ALLOCATIONS` set in its environment,
//! the arena and each agent print on stderr how many allocations their
//! loops made after the first steps; with `FLEET_TRACE_ALLOCATIONS=DIR`
//! too, the call stack of every one of them into `DIR/allocations-PID.txt`
//! (a diagnostic: capturing a stack is slow).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The environment variable that makes the loops report their allocations.
pub const ENV: &str = "FLEET_COUNT_ALLOCATIONS";
/// The environment variable that makes them write their allocations' stacks.
pub const TRACE_ENV: &str = "FLEET_TRACE_ALLOCATIONS";

/// Steps a loop runs before its allocations count (connections are set up,
/// buffers reach their size).
pub const WARM_UP_STEPS: u32 = 2;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    /// Whether stacks are written, and whether one is being written
    /// (capturing a stack allocates too).
    static TRACE: Cell<bool> = const { Cell::new(false) };
    static TRACING: Cell<bool> = const { Cell::new(false) };
    static TRACE_FILE: std::cell::RefCell<Option<std::fs::File>> = const { std::cell::RefCell::new(None) };
}

fn count() {
    if TRACING.try_with(Cell::get).unwrap_or(true) {
        return; // the trace's own allocations do not count
    }
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    if TRACE.try_with(Cell::get).unwrap_or(false) && !TRACING.try_with(|t| t.replace(true)).unwrap_or(true) {
        use std::io::Write;
        let text = format!("allocation:\n{}\nend of allocation\n", std::backtrace::Backtrace::force_capture());
        let _ = TRACE_FILE.try_with(|f| f.borrow_mut().as_mut().map(|f| f.write_all(text.as_bytes())));
        let _ = TRACING.try_with(|t| t.set(false));
    }
}

/// Start writing this thread's allocation stacks into a file of `dir`.
fn start_trace(dir: &std::path::Path) {
    let path = dir.join(format!("allocations-{}.txt", std::process::id()));
    let _ = TRACING.try_with(|t| t.set(true));
    match std::fs::File::create(&path) {
        Ok(f) => {
            let _ = TRACE_FILE.try_with(|t| *t.borrow_mut() = Some(f));
            let _ = TRACE.try_with(|c| c.set(true));
        }
        Err(e) => crate::say!("cannot trace allocations into {}: {e}", path.display()),
    }
    let _ = TRACING.try_with(|t| t.set(false));
}

/// The system allocator, counting.
pub struct Counting;

// SAFETY: every call is passed on to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by this thread so far (0 where [`Counting`] is not the
/// global allocator).
pub fn allocations() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

/// Counts a loop's allocations from its warm-up on, when asked to.
pub struct LoopCount {
    on: bool,
    from: Option<u64>,
    steps: u32,
}

impl LoopCount {
    pub fn from_env() -> LoopCount {
        LoopCount { on: std::env::var_os(ENV).is_some(), from: None, steps: 0 }
    }

    /// A step of the loop is done.
    #[inline]
    pub fn step(&mut self) {
        if self.on {
            self.steps += 1;
            if self.steps == WARM_UP_STEPS {
                if let Some(dir) = std::env::var_os(TRACE_ENV) {
                    start_trace(std::path::Path::new(&dir));
                }
                self.from = Some(allocations());
            }
        }
    }

    /// Print `who: N allocations in M steps (K before)` on stderr, if asked
    /// to: K, the allocations of start-up and warm-up, shows the counter
    /// counts.
    pub fn report(&self, who: &str) {
        if let Some(from) = self.from {
            let _ = TRACE.try_with(|c| c.set(false));
            let n = allocations() - from;
            // One write, so that the lines of a fleet's processes do not mix.
            let steps = crate::text::count((self.steps - WARM_UP_STEPS) as u64, "step");
            let line = format!("{who}: {} in {steps} ({from} before)\n", crate::text::count(n, "allocation"));
            let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
        }
    }
}
