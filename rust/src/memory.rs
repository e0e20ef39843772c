//! Sizes and allocations of the large buffers, checked: a size that overflows
//! or a buffer the allocator refuses is a [`RailvibError::OutOfMemory`]
//! naming the quantity and the bytes requested (a Python `MemoryError`),
//! never a panic or an abort of the process.

use faer::Mat;

use crate::error::{RailvibError, Result};

/// `counts[0] * counts[1] * ...` elements of `elem_bytes` bytes each, in bytes,
/// or `OutOfMemory { bytes: None }` when the product overflows `usize`.
pub fn bytes_of(quantity: &str, counts: &[usize], elem_bytes: usize) -> Result<usize> {
    counts
        .iter()
        .try_fold(elem_bytes, |acc, &n| acc.checked_mul(n))
        .ok_or_else(|| RailvibError::OutOfMemory { quantity: quantity.to_string(), bytes: None })
}

/// The product of `counts` (a number of elements), checked as [`bytes_of`].
pub fn count_of(quantity: &str, counts: &[usize]) -> Result<usize> {
    bytes_of(quantity, counts, 1)
}

fn refused(quantity: &str, bytes: Option<usize>) -> RailvibError {
    RailvibError::OutOfMemory { quantity: quantity.to_string(), bytes }
}

/// Element types whose all-zero bit pattern is the value zero.
pub trait Zeroed: Copy {}
impl Zeroed for f64 {}
impl Zeroed for u32 {}
impl Zeroed for usize {}

/// A vector of `n` zeros, allocated fallibly.  The memory comes zeroed from
/// the allocator (for large buffers: fresh pages, mapped on first write, as
/// `vec![0.0; n]` does), so no page is touched here.
pub fn zeroed_vec<T: Zeroed>(quantity: &str, n: usize) -> Result<Vec<T>> {
    let size = std::mem::size_of::<T>();
    let bytes = bytes_of(quantity, &[n], size)?;
    if bytes == 0 {
        return Ok(Vec::new());
    }
    let layout = std::alloc::Layout::array::<T>(n).map_err(|_| refused(quantity, Some(bytes)))?;
    // SAFETY: the layout has a non-zero size; a non-null result is a block of
    // `n` zeroed `T` from the global allocator with exactly this layout, which
    // is what `Vec::from_raw_parts` requires, and zero bits are a valid `T`.
    unsafe {
        let ptr = std::alloc::alloc_zeroed(layout) as *mut T;
        if ptr.is_null() {
            return Err(refused(quantity, Some(bytes)));
        }
        Ok(Vec::from_raw_parts(ptr, n, n))
    }
}

/// Reserve room for `additional` more elements of `v`, fallibly.
pub fn try_reserve<T>(v: &mut Vec<T>, quantity: &str, additional: usize) -> Result<()> {
    v.try_reserve(additional).map_err(|_| {
        let bytes = v.len().checked_add(additional).and_then(|n| n.checked_mul(std::mem::size_of::<T>()));
        refused(quantity, bytes)
    })
}

/// An empty vector with room for `n` elements, allocated fallibly.
pub fn with_capacity<T>(quantity: &str, n: usize) -> Result<Vec<T>> {
    let mut v = Vec::new();
    try_reserve(&mut v, quantity, n)?;
    Ok(v)
}

/// A dense `nrows x ncols` matrix of zeros, allocated fallibly.
pub fn zeros_mat(quantity: &str, nrows: usize, ncols: usize) -> Result<Mat<f64>> {
    let bytes = bytes_of(quantity, &[nrows, ncols], std::mem::size_of::<f64>())?;
    let mut m = Mat::<f64>::new();
    m.try_reserve(nrows, ncols).map_err(|_| refused(quantity, Some(bytes)))?;
    m.resize_with(nrows, ncols, |_, _| 0.0);
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked_products() {
        assert_eq!(bytes_of("records", &[200, 1000], 8).unwrap(), 1_600_000);
        assert_eq!(count_of("cells", &[]).unwrap(), 1);
        let err = bytes_of("records", &[usize::MAX / 4, 3], 8).unwrap_err();
        assert_eq!(err, RailvibError::OutOfMemory { quantity: "records".into(), bytes: None });
        assert!(err.to_string().contains("records") && err.to_string().contains("overflows"), "{err}");
    }

    #[test]
    fn impossible_allocations_are_errors_not_aborts() {
        // 2^60 bytes: more than any machine has; the allocator refuses it.
        let n = 1usize << 57;
        let err = zeroed_vec::<f64>("history", n).unwrap_err();
        assert_eq!(err, RailvibError::OutOfMemory { quantity: "history".into(), bytes: Some(n * 8) });
        assert!(zeroed_vec::<f64>("history", usize::MAX / 2).is_err());
        let mut v: Vec<f64> = Vec::new();
        assert!(try_reserve(&mut v, "time", n).is_err());
        assert!(zeros_mat("inverse columns", 1 << 30, 1 << 30).is_err());
    }

    #[test]
    fn small_allocations_are_zeroed() {
        let v = zeroed_vec::<f64>("x", 1000).unwrap();
        assert_eq!(v.len(), 1000);
        assert!(v.iter().all(|&x| x == 0.0));
        assert!(zeroed_vec::<u32>("x", 0).unwrap().is_empty());
        let m = zeros_mat("m", 3, 4).unwrap();
        assert_eq!((m.nrows(), m.ncols()), (3, 4));
        assert!((0..3).all(|i| (0..4).all(|j| m[(i, j)] == 0.0)));
    }
}
