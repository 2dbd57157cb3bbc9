//! The counter sees an allocation, a reallocation and a zeroed allocation, and only this thread's.

#[global_allocator]
static GLOBAL: brace_testkit::Counting = brace_testkit::Counting;

use brace_testkit::allocations_during;
use std::hint::black_box;

#[test]
fn counts_this_threads_allocations() {
    assert_eq!(allocations_during(|| drop(black_box(Box::new(7u64)))), 1, "one allocation");
    let mut v: Vec<u8> = Vec::with_capacity(4);
    assert_eq!(allocations_during(|| v.extend_from_slice(black_box(&[0u8; 64]))), 1, "one reallocation");
    assert_eq!(allocations_during(|| drop(black_box(vec![0u8; 1 << 16]))), 1, "one zeroed allocation");
    assert_eq!(
        allocations_during(|| {
            black_box(v.iter().map(|&x| x as u64).sum::<u64>());
        }),
        0,
        "no allocation"
    );
    // Spawning a thread allocates in this thread; the child's own allocations must not add to it.
    let spawn = |child_allocates: bool| {
        allocations_during(|| {
            std::thread::scope(|s| {
                s.spawn(|| if child_allocates { black_box(vec![1u8; 1000]).len() } else { 0 }).join().unwrap();
            })
        })
    };
    assert_eq!(spawn(true), spawn(false), "another thread's allocation counted here");
}
