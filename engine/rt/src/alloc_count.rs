//! A counting global allocator with a start-up pool for the loop threads.
//!
//! The binary installs [`Counting`] as its global allocator. Every thread counts its own calls
//! into the system allocator in a thread-local, so a loop thread can read how many it made,
//! unaffected by the log thread beside it.
//!
//! A loop thread may also switch on [`use_pool`]: its small allocations (≤ 128 bytes) are then
//! served in constant time from a fixed pool reserved in `.bss` and threaded onto a free list at
//! start-up, never from the system heap. This is for the one allocation left on the loop path,
//! which is iceoryx2 0.10's: `Publisher::loan_uninit` creates an `Rc` per sample. Blocks go
//! back to the pool from whichever thread frees them.
//!
//! # Soundness of the pool
//!
//! The free list is a Treiber stack. Pushes may come from any thread; a pop is ABA-safe only
//! while no other thread pops at the same time (between a popper's load of the head and its
//! compare-exchange, another popper could take the head and a pusher give it back with a
//! different successor). So the pool has one owner at a time, by construction: [`use_pool`]
//! takes the pool for the calling thread with a compare-exchange on an owner word, refuses
//! ([`PoolBusy`]) while another thread holds it, and only the owner pops. A thread gives the
//! pool back with `use_pool(false)`; a thread that exits holding it keeps it (no other thread
//! can pop again in that process, which is safe).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};

static NEXT_THREAD: AtomicU64 = AtomicU64::new(1);

thread_local! {
    /// This thread's id for the pool's owner word (never 0), drawn on first use.
    static THREAD_ID: Cell<u64> = const { Cell::new(0) };
    static SYSTEM_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static POOL_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static POOL_ON: Cell<bool> = const { Cell::new(false) };
}

const BLOCK: usize = 128;
const BLOCKS: usize = 8192;

#[repr(C, align(128))]
struct Block(UnsafeCell<[u8; BLOCK]>);

struct Pool {
    blocks: [Block; BLOCKS],
    /// Head of the free list: each free block's first word points to the next free block.
    head: AtomicPtr<u8>,
    ready: AtomicBool,
    exhausted: AtomicU64,
    /// The thread that may pop (0: none).
    owner: AtomicU64,
}

// SAFETY: the blocks are only reached through the free list, whose head is atomic; a block is
// owned by exactly one party at a time (the list, or the caller that popped it).
unsafe impl Sync for Pool {}

static POOL: Pool = Pool {
    blocks: [const { Block(UnsafeCell::new([0; BLOCK])) }; BLOCKS],
    head: AtomicPtr::new(std::ptr::null_mut()),
    ready: AtomicBool::new(false),
    exhausted: AtomicU64::new(0),
    owner: AtomicU64::new(0),
};

impl Pool {
    fn range(&self) -> (usize, usize) {
        let start = self.blocks.as_ptr() as usize;
        (start, start + BLOCK * BLOCKS)
    }

    fn contains(&self, p: *mut u8) -> bool {
        let (a, b) = self.range();
        (a..b).contains(&(p as usize))
    }

    /// Threads every block onto the free list, once.
    fn init(&self) {
        if self.ready.swap(true, Ordering::AcqRel) {
            return;
        }
        for b in self.blocks.iter() {
            self.push(b.0.get().cast());
        }
    }

    fn push(&self, p: *mut u8) {
        let mut head = self.head.load(Ordering::Acquire);
        loop {
            // SAFETY: `p` is a pool block owned by the caller, 128-byte aligned, so its first
            // word is writable and aligned for a pointer.
            unsafe { p.cast::<*mut u8>().write(head) };
            match self
                .head
                .compare_exchange_weak(head, p, Ordering::AcqRel, Ordering::Acquire)
            {
                Ok(_) => return,
                Err(h) => head = h,
            }
        }
    }

    /// Pops a block. Only the owner pops (`POOL_ON` is set only on the thread that holds the
    /// owner word), so no block can be popped by another thread and pushed back between this
    /// thread's load and its compare-exchange (no ABA).
    fn pop(&self) -> Option<*mut u8> {
        let mut head = self.head.load(Ordering::Acquire);
        loop {
            if head.is_null() {
                self.exhausted.fetch_add(1, Ordering::Relaxed);
                return None;
            }
            // SAFETY: `head` is a free block on the list; its first word holds the next one.
            let next = unsafe { head.cast::<*mut u8>().read() };
            match self
                .head
                .compare_exchange_weak(head, next, Ordering::AcqRel, Ordering::Acquire)
            {
                Ok(_) => return Some(head),
                Err(h) => head = h,
            }
        }
    }
}

/// Forwards to the system allocator and counts its calls per thread; serves pool-enabled
/// threads' small allocations from the start-up pool.
pub struct Counting;

fn count(c: &'static std::thread::LocalKey<Cell<u64>>) {
    let _ = c.try_with(|c| c.set(c.get() + 1));
}

fn pooled(layout: &Layout) -> bool {
    layout.size() <= BLOCK
        && layout.align() <= BLOCK
        && POOL_ON.try_with(|p| p.get()).unwrap_or(false)
}

// SAFETY: system allocations are forwarded unchanged to the system allocator. Pool blocks are
// 128 bytes, 128-aligned, handed to one owner at a time, and only for layouts that fit them;
// `dealloc` recognises them by address, so each pointer goes back where it came from. The
// counters and flags are const-initialised thread-locals, whose access never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if pooled(&layout) {
            if let Some(p) = POOL.pop() {
                count(&POOL_ALLOCS);
                return p;
            }
        }
        count(&SYSTEM_ALLOCS);
        // SAFETY: forwarded with the caller's layout, which the caller guarantees is valid.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if POOL.contains(ptr) {
            POOL.push(ptr);
            return;
        }
        // SAFETY: `ptr` came from `System.alloc` or `System.realloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if POOL.contains(ptr) {
            // SAFETY: the caller guarantees `new_size` with `layout.align()` is a valid layout.
            let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
            // SAFETY: a fresh allocation for a valid layout.
            let new = unsafe { self.alloc(new_layout) };
            if !new.is_null() {
                // SAFETY: both regions are valid for the smaller size and do not overlap.
                unsafe { std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size)) };
                POOL.push(ptr);
            }
            return new;
        }
        count(&SYSTEM_ALLOCS);
        // SAFETY: as for `dealloc`; the caller guarantees `new_size` is valid for `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Calls into the system allocator made so far by the calling thread (0 where [`Counting`] is
/// not installed).
pub fn this_thread() -> u64 {
    SYSTEM_ALLOCS.with(|c| c.get())
}

/// Allocations the calling thread had served from the start-up pool.
pub fn pool_allocations() -> u64 {
    POOL_ALLOCS.with(|c| c.get())
}

/// Times the pool was empty and a pool-enabled allocation fell back to the system heap.
pub fn pool_exhausted() -> u64 {
    POOL.exhausted.load(Ordering::Relaxed)
}

/// The pool is held by another thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoolBusy;

impl std::fmt::Display for PoolBusy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the allocator pool is held by another thread")
    }
}

impl std::error::Error for PoolBusy {}

fn thread_id() -> u64 {
    THREAD_ID.with(|id| {
        if id.get() == 0 {
            id.set(NEXT_THREAD.fetch_add(1, Ordering::Relaxed));
        }
        id.get()
    })
}

/// Serves the calling thread's small allocations from the start-up pool (threaded on first
/// use, so call this at start-up), or stops doing so and gives the pool back.
///
/// # Errors
/// [`PoolBusy`] when another thread holds the pool: one thread at a time, so that the pool's
/// lock-free free list has a single popper (see the module's "Soundness").
pub fn use_pool(on: bool) -> Result<(), PoolBusy> {
    let me = thread_id();
    if on {
        match POOL
            .owner
            .compare_exchange(0, me, Ordering::AcqRel, Ordering::Acquire)
        {
            Ok(_) => {}
            Err(holder) if holder == me => {}
            Err(_) => return Err(PoolBusy),
        }
        POOL.init();
        POOL_ON.with(|p| p.set(true));
    } else {
        POOL_ON.with(|p| p.set(false));
        let _ = POOL
            .owner
            .compare_exchange(me, 0, Ordering::AcqRel, Ordering::Acquire);
    }
    Ok(())
}

/// Whether the calling thread holds the pool.
pub fn holds_pool() -> bool {
    POOL.owner.load(Ordering::Acquire) == thread_id()
}
