//! Flush-to-zero and denormals-are-zero, which Embree asks for on every thread that traces:
//! denormal arithmetic in traversal is many times slower and Embree warns without it.

/// Sets the FTZ and DAZ bits of this thread's MXCSR (x86-64; a no-op elsewhere).
pub fn enable_flush_to_zero() {
    #[cfg(target_arch = "x86_64")]
    {
        const FTZ: u32 = 1 << 15;
        const DAZ: u32 = 1 << 6;
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr stores this thread's MXCSR into the local; it touches nothing else.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags))
        };
        csr |= FTZ | DAZ;
        // SAFETY: ldmxcsr loads a value read from MXCSR with only the FTZ/DAZ bits added, which
        // changes how denormals round on this thread and nothing else.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly, preserves_flags))
        };
    }
}

/// Whether this thread has both FTZ and DAZ set (x86-64; `true` elsewhere).
pub fn flush_to_zero_enabled() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: as above, a store of MXCSR into a local.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags))
        };
        csr & 0x8040 == 0x8040
    }
    #[cfg(not(target_arch = "x86_64"))]
    true
}

#[cfg(test)]
mod tests {
    #[test]
    fn sets_both_bits_on_this_thread() {
        std::thread::spawn(|| {
            super::enable_flush_to_zero();
            assert!(super::flush_to_zero_enabled());
        })
        .join()
        .unwrap();
    }
}
