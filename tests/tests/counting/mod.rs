//! A global allocator that counts allocations, for tests that prove or
//! measure what allocates: in every thread (a round's parallel solves),
//! and in the calling thread alone, which the test harness's own threads
//! (reporting other tests while one is measured) cannot disturb.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

pub struct Counting;

/// Allocations in every thread (a round's report; not every test file reads it).
#[allow(dead_code)]
pub static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Const-initialised without a destructor: using it allocates nothing.
    static HERE: Cell<usize> = const { Cell::new(0) };
}

/// Allocations in the calling thread so far.
pub fn in_this_thread() -> usize {
    HERE.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // Not available while a thread is torn down: that thread measures nothing.
        let _ = HERE.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;
