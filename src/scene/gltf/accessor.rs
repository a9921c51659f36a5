//! Bounds-checked accessor reading: strided (interleaved) views, sparse substitution, every
//! component type with glTF's normalisation rules.
//!
//! The `gltf` crate's `Reader` handles sparse accessors, but it trusts the file: a `byteStride`
//! smaller than the element, a declared type that differs from the one asked for, or a sparse
//! accessor with too few values make it panic (or trip debug assertions). Scene files are
//! untrusted, so accessors are read here, with every range checked and every failure an error.

use std::sync::atomic::{AtomicUsize, Ordering};

use gltf::accessor::{DataType, Dimensions};
use gltf::Accessor;

/// How much accessor data one file may decode in all, as a multiple of the bytes of its buffers.
/// Every accessor is checked against the data it reads, but an accessor may be read many times
/// (a thousand primitives sharing one POSITION accessor) and one without a buffer view is zeros
/// sized by a number in the JSON alone; the budget bounds both by the data the file has.
const BUDGET_PER_BUFFER_BYTE: usize = 16;
/// Budget every file has on top of that (small files, accessors without buffer views).
const BUDGET_SLACK_BYTES: usize = 1 << 20;

/// A file's buffers as loaded, and the buffer views decoded from compressed streams
/// (`EXT_meshopt_compression`), which stand in for the views' bytes.
#[derive(Debug, Default)]
pub(super) struct Buffers {
    pub data: Vec<Vec<u8>>,
    /// Decoded bytes by buffer view index.
    pub views: std::collections::HashMap<usize, Vec<u8>>,
    /// Accessors filled by a Draco stream (`KHR_draco_mesh_compression`): their elements,
    /// tightly packed, by accessor index.
    pub accessors: std::collections::HashMap<usize, Vec<u8>>,
}

/// What is left of a file's decoding budget (see [`BUDGET_PER_BUFFER_BYTE`]). Atomic so that
/// the loader's context can be shared with the thread decoding images (which take nothing
/// from it); the geometry's reads take from it one after another.
pub(super) struct Budget {
    total: usize,
    left: AtomicUsize,
}

impl Budget {
    /// The budget of a file whose buffers are `buffers` (decoded compressed views included).
    pub(super) fn for_buffers(buffers: &Buffers) -> Budget {
        let present: usize = buffers.data.iter().map(Vec::len).sum::<usize>()
            + buffers.views.values().map(Vec::len).sum::<usize>()
            + buffers.accessors.values().map(Vec::len).sum::<usize>();
        let total = present
            .saturating_mul(BUDGET_PER_BUFFER_BYTE)
            .saturating_add(BUDGET_SLACK_BYTES);
        Budget {
            total,
            left: AtomicUsize::new(total),
        }
    }

    /// Takes `bytes` from the budget, or says why not (before anything is allocated).
    pub(super) fn take(&self, bytes: usize) -> Result<(), String> {
        let taken = self
            .left
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |left| {
                left.checked_sub(bytes)
            });
        match taken {
            Ok(_) => Ok(()),
            Err(_) => Err(format!(
                "decoding {bytes} more bytes would exceed the file's budget of {} bytes \
                 ({BUDGET_PER_BUFFER_BYTE} × its buffer bytes + {BUDGET_SLACK_BYTES}): too many \
                 elements without a buffer view, or accessors read too many times",
                self.total
            )),
        }
    }
}

/// Reads an accessor of `N` components per element (SCALAR = 1 ... VEC4 = 4) as floats,
/// normalising integer components when the accessor says `normalized`.
pub(super) fn read_floats<const N: usize>(
    accessor: &Accessor<'_>,
    buffers: &Buffers,
    budget: &Budget,
) -> Result<Vec<[f32; N]>, String> {
    let dims = accessor.dimensions();
    if dims.multiplicity() != N || matches!(dims, Dimensions::Mat2) {
        return Err(format!(
            "accessor {}: expected {N} components per element, found {dims:?}",
            accessor.index()
        ));
    }
    let ty = accessor.data_type();
    let normalized = accessor.normalized();
    let bytes = packed(accessor, buffers, budget)
        .map_err(|e| format!("accessor {}: {e}", accessor.index()))?;
    let size = ty.size();
    Ok(bytes
        .chunks_exact(size * N)
        .map(|element| std::array::from_fn(|c| decode_f32(&element[c * size..], ty, normalized)))
        .collect())
}

/// Reads a SCALAR accessor of unsigned integers (vertex indices).
pub(super) fn read_indices(
    accessor: &Accessor<'_>,
    buffers: &Buffers,
    budget: &Budget,
) -> Result<Vec<u32>, String> {
    let ty = accessor.data_type();
    if accessor.dimensions() != Dimensions::Scalar
        || !matches!(ty, DataType::U8 | DataType::U16 | DataType::U32)
    {
        return Err(format!(
            "accessor {}: indices must be SCALAR unsigned integers, found {:?} {ty:?}",
            accessor.index(),
            accessor.dimensions()
        ));
    }
    let bytes = packed(accessor, buffers, budget)
        .map_err(|e| format!("accessor {}: {e}", accessor.index()))?;
    Ok(bytes
        .chunks_exact(ty.size())
        .map(|c| decode_u32(c, ty))
        .collect())
}

/// The accessor's elements tightly packed (`count × element size` bytes), sparse substitution
/// applied. The bytes are taken from `budget` before they are allocated.
fn packed(accessor: &Accessor<'_>, buffers: &Buffers, budget: &Budget) -> Result<Vec<u8>, String> {
    let elem_size = accessor.size();
    let count = accessor.count();
    let len = count
        .checked_mul(elem_size)
        .ok_or_else(|| format!("{count} elements of {elem_size} bytes overflow"))?;
    if let Some(decoded) = buffers.accessors.get(&accessor.index()) {
        if decoded.len() != len {
            return Err(format!(
                "{} decoded bytes for {count} elements of {elem_size} bytes",
                decoded.len()
            ));
        }
        budget.take(len)?;
        return Ok(decoded.clone());
    }
    let mut out = match accessor.view() {
        Some(view) => {
            let data = view_slice(&view, buffers)?;
            let stride = view.stride().unwrap_or(elem_size);
            // Checked against the view first, so that a count the view cannot hold is reported
            // as such rather than as a budget overrun.
            check_fits(data.len(), accessor.offset(), stride, elem_size, count)?;
            budget.take(len)?;
            gather(data, accessor.offset(), stride, elem_size, count)?
        }
        None => {
            budget
                .take(len)
                .map_err(|e| format!("{count} elements without a buffer view: {e}"))?;
            vec![0; len]
        }
    };
    if let Some(sparse) = accessor.sparse() {
        apply_sparse(&mut out, &sparse, elem_size, buffers)?;
    }
    Ok(out)
}

/// The bytes of a buffer view in the file's loaded buffers, checked against its buffer.
pub(super) fn view_bytes<'b>(
    view: &gltf::buffer::View<'_>,
    data: &'b [Vec<u8>],
) -> Result<&'b [u8], String> {
    let buffer = data.get(view.buffer().index()).ok_or_else(|| {
        format!(
            "buffer view {}: buffer {} not loaded",
            view.index(),
            view.buffer().index()
        )
    })?;
    let start = view.offset();
    start
        .checked_add(view.length())
        .and_then(|end| buffer.get(start..end))
        .ok_or_else(|| {
            format!(
                "buffer view {} (bytes {start}..+{}) lies outside buffer {} ({} bytes)",
                view.index(),
                view.length(),
                view.buffer().index(),
                buffer.len()
            )
        })
}

/// The bytes of a buffer view (its decoded stream where it is compressed), checked against
/// its buffer.
pub(super) fn view_slice<'b>(
    view: &gltf::buffer::View<'_>,
    buffers: &'b Buffers,
) -> Result<&'b [u8], String> {
    match buffers.views.get(&view.index()) {
        Some(decoded) => Ok(decoded),
        None => view_bytes(view, &buffers.data),
    }
}

/// Copies `count` elements of `elem_size` bytes, `stride` apart, starting at `offset`.
fn gather(
    data: &[u8],
    offset: usize,
    stride: usize,
    elem_size: usize,
    count: usize,
) -> Result<Vec<u8>, String> {
    if count == 0 {
        return Ok(Vec::new());
    }
    check_fits(data.len(), offset, stride, elem_size, count)?;
    let mut out = Vec::with_capacity(count * elem_size);
    for i in 0..count {
        let start = offset + i * stride;
        out.extend_from_slice(&data[start..start + elem_size]);
    }
    Ok(out)
}

/// Checks that `count` elements of `elem_size` bytes, `stride` apart from `offset`, lie within
/// `len` bytes.
fn check_fits(
    len: usize,
    offset: usize,
    stride: usize,
    elem_size: usize,
    count: usize,
) -> Result<(), String> {
    if count == 0 {
        return Ok(());
    }
    if stride < elem_size {
        return Err(format!(
            "byteStride {stride} is smaller than the element ({elem_size} bytes)"
        ));
    }
    let end = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(offset))
        .and_then(|n| n.checked_add(elem_size));
    match end {
        Some(end) if end <= len => Ok(()),
        _ => Err(format!(
            "{count} elements of {elem_size} bytes (stride {stride}, offset {offset}) do not fit \
             in the buffer view's {len} bytes"
        )),
    }
}

/// Overwrites the elements that a sparse accessor lists with its values.
fn apply_sparse(
    out: &mut [u8],
    sparse: &gltf::accessor::sparse::Sparse<'_>,
    elem_size: usize,
    buffers: &Buffers,
) -> Result<(), String> {
    let n = sparse.count();
    let indices = sparse.indices();
    let index_type = match indices.index_type() {
        gltf::accessor::sparse::IndexType::U8 => DataType::U8,
        gltf::accessor::sparse::IndexType::U16 => DataType::U16,
        gltf::accessor::sparse::IndexType::U32 => DataType::U32,
    };
    let index_size = index_type.size();
    let index_bytes = gather(
        view_slice(&indices.view(), buffers)?,
        indices.offset(),
        index_size,
        index_size,
        n,
    )
    .map_err(|e| format!("sparse indices: {e}"))?;
    let values = sparse.values();
    let value_bytes = gather(
        view_slice(&values.view(), buffers)?,
        values.offset(),
        elem_size,
        elem_size,
        n,
    )
    .map_err(|e| format!("sparse values: {e}"))?;
    substitute(out, &index_bytes, index_type, &value_bytes, elem_size)
}

/// The sparse substitution itself: element `indices[k]` of `out` becomes `values[k]`.
fn substitute(
    out: &mut [u8],
    index_bytes: &[u8],
    index_type: DataType,
    value_bytes: &[u8],
    elem_size: usize,
) -> Result<(), String> {
    let count = out.len() / elem_size.max(1);
    let targets = index_bytes
        .chunks_exact(index_type.size())
        .map(|c| decode_u32(c, index_type));
    for (target, value) in targets.zip(value_bytes.chunks_exact(elem_size)) {
        let t = target as usize;
        if t >= count {
            return Err(format!("sparse index {t} out of range ({count} elements)"));
        }
        out[t * elem_size..(t + 1) * elem_size].copy_from_slice(value);
    }
    Ok(())
}

/// One component as f32. Normalised integers map to [0, 1] (unsigned) or [-1, 1] (signed, with
/// the most negative value clamped), as the glTF specification's table defines.
fn decode_f32(b: &[u8], ty: DataType, normalized: bool) -> f32 {
    let (value, scale) = match ty {
        DataType::F32 => return f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        DataType::I8 => (b[0] as i8 as f32, 127.0),
        DataType::U8 => (b[0] as f32, 255.0),
        DataType::I16 => (i16::from_le_bytes([b[0], b[1]]) as f32, 32767.0),
        DataType::U16 => (u16::from_le_bytes([b[0], b[1]]) as f32, 65535.0),
        DataType::U32 => (
            u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
            u32::MAX as f32,
        ),
    };
    if normalized {
        (value / scale).max(-1.0)
    } else {
        value
    }
}

/// One unsigned integer component (U8/U16/U32); other types do not reach here.
fn decode_u32(b: &[u8], ty: DataType) -> u32 {
    match ty {
        DataType::U8 => b[0] as u32,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_is_sixteen_times_the_buffers_plus_a_mebibyte() {
        let budget = Budget::for_buffers(&Buffers {
            data: vec![vec![0; 1000]],
            views: [(3, vec![0; 24])].into(),
            accessors: Default::default(),
        });
        assert_eq!(budget.total, 16 * 1024 + (1 << 20));
        budget.take(1 << 20).unwrap();
        budget.take(16 * 1024).unwrap();
        let e = budget.take(1).unwrap_err();
        assert!(e.contains("budget of 1064960 bytes"), "{e}");
        // Nothing is taken by a refused request.
        budget.take(0).unwrap();
    }

    #[test]
    fn gather_reads_interleaved_elements() {
        // Two 2-byte elements interleaved with 2 bytes of something else: stride 4.
        let data = [1, 2, 9, 9, 3, 4, 9, 9];
        assert_eq!(gather(&data, 0, 4, 2, 2).unwrap(), vec![1, 2, 3, 4]);
        assert_eq!(gather(&data, 2, 4, 2, 1).unwrap(), vec![9, 9]);
        // The last element need not be followed by a full stride.
        assert_eq!(gather(&data[..6], 0, 4, 2, 2).unwrap(), vec![1, 2, 3, 4]);
    }

    #[test]
    fn gather_refuses_overruns_small_strides_and_overflow() {
        let data = [0u8; 8];
        assert!(gather(&data, 0, 4, 4, 3).is_err());
        assert!(gather(&data, 6, 4, 4, 1).is_err());
        assert!(gather(&data, 0, 2, 4, 2).is_err());
        assert!(gather(&data, usize::MAX, 4, 4, 1).is_err());
        assert!(gather(&data, 0, usize::MAX, 4, 3).is_err());
        assert!(gather(&data, 0, 4, 4, 0).unwrap().is_empty());
    }

    #[test]
    fn sparse_substitution_replaces_listed_elements_and_checks_indices() {
        let mut out = vec![0u8; 4 * 2]; // four u16 elements
        let indices = [1u8, 3];
        let values = [0xAA, 0xBB, 0xCC, 0xDD];
        substitute(&mut out, &indices, DataType::U8, &values, 2).unwrap();
        assert_eq!(out, vec![0, 0, 0xAA, 0xBB, 0, 0, 0xCC, 0xDD]);
        let e = substitute(&mut out, &[4], DataType::U8, &values[..2], 2).unwrap_err();
        assert!(e.contains("out of range"), "{e}");
    }

    #[test]
    fn normalised_integers_follow_the_specification() {
        assert_eq!(decode_f32(&[255], DataType::U8, true), 1.0);
        assert_eq!(decode_f32(&[255], DataType::U8, false), 255.0);
        assert_eq!(decode_f32(&[0x81], DataType::I8, true), -1.0); // -127
        assert_eq!(decode_f32(&[0x80], DataType::I8, true), -1.0); // -128 clamps
        assert_eq!(
            decode_f32(&0x7fffi16.to_le_bytes(), DataType::I16, true),
            1.0
        );
        assert_eq!(
            decode_f32(&0xffffu16.to_le_bytes(), DataType::U16, true),
            1.0
        );
        assert_eq!(decode_f32(&1.5f32.to_le_bytes(), DataType::F32, true), 1.5);
        assert_eq!(decode_u32(&[7, 1], DataType::U16), 263);
    }
}
