//! No heap allocation per step: a counting allocator watches this thread
//! while whole steps of the in-process runner execute.

use fleet::sim::{Setup, Sim};
use fleet_services::config::{CommLevel, RunConfig, Task};
use fleet_services::params::Params;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn steps_do_not_allocate() {
    for task in [Task::Forage, Task::Consume, Task::Graze] {
        for comm in [CommLevel::None, CommLevel::State, CommLevel::Goal] {
            for profile in ["baseline", "drv1"] {
                let mut config = RunConfig::new(task, comm, 5, 7, 3, 1);
                config.degradation.drop_rate = 0.2;
                config.degradation.delay = 2;
                let mut sim = Sim::new(Setup::new(config, Params::builtin(), &[profile.to_string()]).unwrap()).unwrap();
                sim.step();
                let before = allocations();
                let mut steps = 0;
                while !sim.finished() && steps < 2000 {
                    sim.step();
                    steps += 1;
                }
                let during = allocations() - before;
                assert!(steps > 10, "{task}/{comm}/{profile}: only {steps} steps");
                assert_eq!(during, 0, "{task}/{comm}/{profile}: {during} allocations in {steps} steps");
            }
        }
    }
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(10));
    drop(v);
    assert!(allocations() > before);
}
