//! The allocator pool from two threads: one owner at a time (a second thread is refused until
//! the first gives it back), and blocks freed by another thread while the owner keeps
//! allocating are handed out once each (no block is served twice: every block's contents
//! survive until its owner checks them).
use armloop_rt::alloc_count::{holds_pool, pool_allocations, use_pool, Counting, PoolBusy};
use std::sync::mpsc;

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn one_owner_at_a_time_and_frees_from_another_thread() {
    // One owner at a time.
    use_pool(true).unwrap();
    assert!(holds_pool());
    let refused = std::thread::spawn(|| (use_pool(true), holds_pool()))
        .join()
        .unwrap();
    assert_eq!(refused, (Err(PoolBusy), false));
    use_pool(false).unwrap();
    let taken = std::thread::spawn(|| {
        let r = use_pool(true);
        let held = holds_pool();
        use_pool(false).unwrap();
        (r, held)
    })
    .join()
    .unwrap();
    assert_eq!(taken, (Ok(()), true));

    // The owner allocates 64-byte blocks stamped with their number and sends them to a second
    // thread, which checks the stamp and frees them (pushes onto the free list) while the
    // owner goes on popping. A block handed out twice would be stamped twice: the checker
    // would see the later stamp in the earlier box.
    const N: u64 = 200_000;
    let (tx, rx) = mpsc::sync_channel::<(u64, Box<[u64; 8]>)>(256);
    let checker = std::thread::spawn(move || {
        let mut bad = 0u64;
        let mut seen = 0u64;
        for (i, b) in rx {
            if b.iter().any(|x| *x != i) {
                bad += 1;
            }
            seen += 1;
            drop(b);
        }
        (seen, bad)
    });
    let owner = std::thread::spawn(move || {
        use_pool(true).unwrap();
        let before = pool_allocations();
        let mut held = Vec::with_capacity(64);
        for i in 0..N {
            let b = Box::new([i; 8]);
            // Keep a few a while, so that pops and pushes interleave at different depths.
            if i % 7 == 0 {
                held.push((i, b));
                if held.len() == 64 {
                    for (j, h) in held.drain(..) {
                        assert!(h.iter().all(|x| *x == j), "block {j} was served twice");
                        tx.send((j, h)).unwrap();
                    }
                }
            } else {
                tx.send((i, b)).unwrap();
            }
        }
        for (j, h) in held.drain(..) {
            tx.send((j, h)).unwrap();
        }
        let served = pool_allocations() - before;
        use_pool(false).unwrap();
        served
    });
    let served = owner.join().unwrap();
    let (seen, bad) = checker.join().unwrap();
    assert_eq!(seen, N);
    assert_eq!(bad, 0, "blocks served twice");
    assert!(served >= N, "the boxes came from the pool: {served}");
}
