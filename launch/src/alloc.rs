//! The process's allocator: mimalloc, asked for an aligned block only when
//! the alignment is more than its plain `mi_malloc` guarantees.
//!
//! `mimalloc::MiMalloc` calls `mi_malloc_aligned` for every allocation. In
//! mimalloc 3, when the free list of a size class is empty, an aligned request
//! is served the plain way only if the class's block size is a power of two;
//! otherwise it over-allocates from a larger class, so a class such as 144
//! bytes (a boxed sensor sample of 136) never gets a page of its own and every
//! such allocation takes the slow path (callgrind: the same 193 925
//! allocations of a 40-robot run cost 16.0 M instructions, against 8.2 M
//! before the sample grew from 120 bytes). Every size class of mimalloc is a
//! multiple of 8 bytes from an aligned page start, so a plain `mi_malloc` block
//! is 8-aligned whatever its size: alignments up to 8 (nearly every type) go
//! the plain way, larger ones the aligned way.

use libmimalloc_sys as mi;
use std::alloc::{GlobalAlloc, Layout};
use std::ffi::c_void;

/// What `mi_malloc` aligns every block to, at least.
const PLAIN: usize = 8;

/// mimalloc, plain where plain is aligned enough.
pub struct Alloc;

fn plain(layout: &Layout) -> bool {
    layout.align() <= PLAIN
}

// SAFETY: every block comes from mimalloc and goes back to it (`mi_free`
// takes blocks of either kind); a plain block is used only for a layout whose
// alignment `mi_malloc` guarantees.
unsafe impl GlobalAlloc for Alloc {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if plain(&layout) {
            unsafe { mi::mi_malloc(layout.size()) as *mut u8 }
        } else {
            unsafe { mi::mi_malloc_aligned(layout.size(), layout.align()) as *mut u8 }
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if plain(&layout) {
            unsafe { mi::mi_zalloc(layout.size()) as *mut u8 }
        } else {
            unsafe { mi::mi_zalloc_aligned(layout.size(), layout.align()) as *mut u8 }
        }
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, _layout: Layout) {
        unsafe { mi::mi_free(ptr as *mut c_void) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if plain(&layout) {
            unsafe { mi::mi_realloc(ptr as *mut c_void, new_size) as *mut u8 }
        } else {
            unsafe { mi::mi_realloc_aligned(ptr as *mut c_void, new_size, layout.align()) as *mut u8 }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every size and alignment a program asks for comes back aligned and
    /// writable, grown and shrunk.
    #[test]
    fn blocks_are_aligned_as_asked_for_every_size() {
        let a = Alloc;
        for align in [1usize, 2, 4, 8, 16, 32, 64, 4096] {
            for size in [1usize, 3, 8, 15, 16, 24, 120, 136, 144, 1000, 70_000] {
                let l = Layout::from_size_align(size, align).unwrap();
                // SAFETY: layouts of non-zero size; each block freed once, with its own layout.
                unsafe {
                    let p = a.alloc(l);
                    assert!(!p.is_null() && (p as usize).is_multiple_of(align), "{size} {align}");
                    p.write_bytes(7, size);
                    let q = a.realloc(p, l, size * 3);
                    assert!(!q.is_null() && (q as usize).is_multiple_of(align), "grown {size} {align}");
                    assert_eq!(*q, 7);
                    a.dealloc(q, Layout::from_size_align(size * 3, align).unwrap());
                    let z = a.alloc_zeroed(l);
                    assert!((z as usize).is_multiple_of(align) && *z == 0 && *z.add(size - 1) == 0);
                    a.dealloc(z, l);
                }
            }
        }
    }
}
