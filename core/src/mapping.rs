//! A few bytes of a file mapped into this process, shared with every other
//! process that maps the same file: where words that several processes
//! change atomically live (the fleet's step count, [`crate::wake`]; the
//! futex floor of `fleet bench`).

use std::fs::File;
use std::os::fd::AsRawFd;
use std::ptr::NonNull;

/// The first `len` bytes of a file, mapped shared and writable; unmapped
/// when dropped.
pub struct Mapping {
    base: NonNull<u8>,
    len: usize,
}

impl Mapping {
    /// Map the first `len` bytes of `file`, which must hold at least that
    /// many. The mapping outlives the descriptor, which may close after.
    pub fn of(file: &File, len: usize) -> std::io::Result<Mapping> {
        // SAFETY: a fresh shared mapping of `len` bytes of an open file;
        // nothing else refers to the address it returns.
        let at = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if at == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Mapping { base: NonNull::new(at.cast::<u8>()).expect("mmap never maps at 0"), len })
    }

    /// The mapping's first byte: page-aligned, `len` bytes from it mapped
    /// for as long as `self` lives.
    pub fn base(&self) -> NonNull<u8> {
        self.base
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: mapped by `of` with this length; no reference into it
        // outlives its owner, which holds `self`.
        unsafe { libc::munmap(self.base.as_ptr().cast(), self.len) };
    }
}
