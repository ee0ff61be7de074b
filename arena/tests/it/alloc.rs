//! The arena's own code allocates nothing per step (rapier's allocations counted separately).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! {
    // Per thread, so tests running beside this one are not counted.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn bump() {
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
    }
}

fn count() -> u64 {
    ALLOCS.with(|n| n.get())
}

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwards to the system allocator with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwards to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: forwards to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn arena_step_allocates_nothing_of_its_own() {
    let mut arena = crate::quiet_arena(5);
    let a = crate::hold(&arena);
    for _ in 0..20 {
        arena.step(&a).unwrap();
    }
    let mut rapier = 0u64;
    let mut mark = 0u64;
    let mut probe = |entering: bool| {
        let now = count();
        if entering {
            mark = now;
        } else {
            rapier += now - mark;
        }
    };
    let start = count();
    COUNTING.with(|c| c.set(true));
    for _ in 0..100 {
        arena.step_probed(&a, &mut probe).unwrap();
    }
    COUNTING.with(|c| c.set(false));
    let total = count() - start;
    let own = total - rapier;
    println!("100 control steps: {total} allocations, {rapier} inside rapier, {own} in the arena");
    assert_eq!(own, 0, "the arena allocated {own} times outside rapier");
}
