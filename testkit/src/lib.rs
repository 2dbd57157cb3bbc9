//! Test support shared by the workspace's crates (a dev-dependency only).
//!
//! [`Counting`] is a global allocator that counts, per thread, every allocation and reallocation
//! it forwards to the system allocator. A test binary installs it once:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: brace_testkit::Counting = brace_testkit::Counting;
//! ```
//!
//! and asserts `brace_testkit::allocations_during(|| hot_path()) == 0`. The counter is
//! thread-local, so tests running in parallel threads of the same binary do not count each
//! other's allocations; work a hot path hands to another thread is not counted.
//!
//! [`TempDir`] is a unique directory under the system temporary directory that is removed when
//! the guard is dropped, also when the test panics; tests, examples and benches write their files
//! there instead of fixed paths in `/tmp`.

mod temp_dir;

pub use temp_dir::{TempDir, KEEP_VAR};

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// A global allocator that counts this thread's allocations and reallocations.
pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the slot may be gone; such allocations are not counted.
    let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
}

// SAFETY: every call is forwarded unchanged to `System`; the counter is a const-initialised
// thread-local `Cell`, which never allocates.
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

/// Allocations made so far by the current thread (through [`Counting`], when it is installed).
pub fn allocations() -> usize {
    ALLOCATIONS.with(|a| a.get())
}

/// The number of allocations the current thread makes while `f` runs.
pub fn allocations_during(f: impl FnOnce()) -> usize {
    let before = allocations();
    f();
    allocations() - before
}
