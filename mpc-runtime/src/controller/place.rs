//! Building a generated controller where it will live — a `static`, a `Box`, or caller
//! storage — without first building it on the stack.
//!
//! A controller holds the dense solver's workspace (about 16·N_VAR² bytes in `f64`: 4 MB at
//! horizon 500 with one input), which does not fit on a thread's stack (2 MiB by default
//! for `std::thread`), and `Box::new(Ctrl::new())` builds it on the stack first. Every
//! controller `#[linear_mpc]` emits implements [`InPlace`]: `init_in_place` writes its fields
//! one by one into a `MaybeUninit` slot (arrays element by element), so no copy of the whole
//! exists anywhere else, and [`InPlace::new_boxed`] (feature `std`) does so into a fresh heap
//! allocation. Its size is the controller's `SIZE_BYTES`.
//!
//! ```ignore
//! use mpc::controller::place::InPlace;
//! let boxed: Box<DoubleIntegratorMpc> = DoubleIntegratorMpc::new_boxed();
//! // or into a static / caller storage:
//! static mut SLOT: core::mem::MaybeUninit<DoubleIntegratorMpc> = core::mem::MaybeUninit::uninit();
//! ```

use core::mem::MaybeUninit;

/// Writes `v` to every element of the array at `dst`, element by element (no temporary array).
///
/// # Safety
///
/// `dst` must be valid for writes and aligned for `[T; N]` (e.g. a field pointer of a
/// `MaybeUninit` slot obtained with `addr_of_mut!`).
#[inline]
pub unsafe fn fill<T: Copy, const N: usize>(dst: *mut [T; N], v: T) {
    let p = dst.cast::<T>();
    for i in 0..N {
        // SAFETY: i < N elements of a valid, aligned [T; N] (the caller's contract).
        unsafe { p.add(i).write(v) };
    }
}

/// Writes `f(i)` to element i of the array at `dst`, element by element (no temporary array).
///
/// # Safety
///
/// As [`fill`]: `dst` valid for writes and aligned for `[T; N]`.
#[inline]
pub unsafe fn fill_with<T, const N: usize>(dst: *mut [T; N], f: impl Fn(usize) -> T) {
    let p = dst.cast::<T>();
    for i in 0..N {
        // SAFETY: i < N elements of a valid, aligned [T; N] (the caller's contract).
        unsafe { p.add(i).write(f(i)) };
    }
}

/// A controller that can be built in place.
///
/// # Safety
///
/// [`InPlace::init_in_place`] must initialise every field of the slot and return a reference
/// to it; the provided constructors rely on that to treat the slot as initialised.
pub unsafe trait InPlace: Sized {
    /// Initialises the controller in `slot` (cold start, the declared references), as `new()`
    /// or `default()` would, without building it anywhere else; returns it.
    fn init_in_place(slot: &mut MaybeUninit<Self>) -> &mut Self;

    /// The controller built directly in a new heap allocation: for controllers too large for
    /// the stack (see the controller's `SIZE_BYTES`).
    #[cfg(feature = "std")]
    fn new_boxed() -> std::boxed::Box<Self> {
        let mut b = std::boxed::Box::<Self>::new_uninit();
        Self::init_in_place(&mut b);
        // SAFETY: `init_in_place` initialised every field (the trait's contract).
        unsafe { b.assume_init() }
    }

    /// The controller by value (what `default()` returns): one copy on the stack.
    fn new_by_value() -> Self {
        let mut s = MaybeUninit::<Self>::uninit();
        Self::init_in_place(&mut s);
        // SAFETY: `init_in_place` initialised every field (the trait's contract).
        unsafe { s.assume_init() }
    }
}

/// Controllers whose `SIZE_BYTES` exceeds this (1 MiB, half the default stack of a
/// `std::thread`) get a compile-time warning suggesting [`InPlace::new_boxed`] or
/// [`InPlace::init_in_place`]; the attribute key `allow_large = true` silences it.
pub const LARGE_BYTES: usize = 1 << 20;
