//! What each codec decoded while a file loaded, and how fast: Draco and meshopt geometry,
//! KTX2 (Basis Universal), PNG, JPEG and WebP textures. `info` prints it as MB/s per codec.

/// One codec's work over a whole load (summed over its streams).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Decoded {
    /// `draco`, `meshopt`, `ktx2-etc1s`, `ktx2-uastc`, `png`, `jpeg`, `webp`.
    pub codec: &'static str,
    /// Streams (compressed primitives, buffer views or images) decoded.
    pub streams: u32,
    /// Compressed bytes read.
    pub input_bytes: u64,
    /// Bytes produced (vertex and index data, or RGBA8 pixels).
    pub output_bytes: u64,
    /// Time spent decoding, seconds on one thread.
    pub seconds: f64,
}

impl Decoded {
    /// Compressed megabytes (10⁶ bytes) read per second.
    pub fn input_mb_per_s(&self) -> f64 {
        self.input_bytes as f64 / 1e6 / self.seconds.max(1e-9)
    }
}

/// Adds one stream of `codec` that read `input` bytes into `output` bytes in `seconds`.
pub fn record(
    log: &mut Vec<Decoded>,
    codec: &'static str,
    input: usize,
    output: usize,
    seconds: f64,
) {
    let entry = match log.iter_mut().position(|d| d.codec == codec) {
        Some(i) => &mut log[i],
        None => {
            log.push(Decoded {
                codec,
                ..Decoded::default()
            });
            let last = log.len() - 1;
            &mut log[last]
        }
    };
    entry.streams += 1;
    entry.input_bytes += input as u64;
    entry.output_bytes += output as u64;
    entry.seconds += seconds;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_of_one_codec_add_up() {
        let mut log = Vec::new();
        record(&mut log, "draco", 10, 100, 0.5);
        record(&mut log, "png", 5, 50, 0.1);
        record(&mut log, "draco", 20, 200, 0.5);
        assert_eq!(log.len(), 2);
        assert_eq!(
            (log[0].streams, log[0].input_bytes, log[0].output_bytes),
            (2, 30, 300)
        );
        assert!((log[0].input_mb_per_s() - 30e-6).abs() < 1e-12);
    }
}
