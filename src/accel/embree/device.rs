//! The Embree device: created once, shared by every scene, and the channel through which Embree
//! reports errors. Errors are never silent: the error callback records Embree's message and
//! every fallible operation checks `rtcGetDeviceError` afterwards.

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;

use super::config::{EmbreeConfig, Isa};
use super::sys;

/// An error reported by Embree.
#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    /// `rtcNewDevice` failed with Embree's default configuration (a CPU without SSE2, no
    /// memory, ...).
    #[error("Embree could not create a device: {0}")]
    Device(String),
    /// A device configuration was refused, by raytree's check of its ISA settings or by Embree
    /// (an ISA the CPU lacks, a malformed value, ...).
    #[error("Embree device configuration \"{config}\": {message}")]
    Config {
        /// The configuration string.
        config: String,
        /// Why it was refused.
        message: String,
    },
    /// An operation failed; `during` says which.
    #[error("Embree error during {during}: {message}")]
    Operation { during: String, message: String },
    /// The scene is too large for Embree's 32-bit ids.
    #[error("scene too large for Embree: {0}")]
    TooLarge(String),
}

/// The message Embree's error callback last recorded. Boxed so its address is stable for the
/// callback's user pointer.
struct ErrorSink(Mutex<Option<String>>);

/// An Embree device (`RTCDevice`).
pub struct Device {
    raw: sys::RTCDevice,
    sink: Box<ErrorSink>,
    config: EmbreeConfig,
}

// SAFETY: Embree devices are thread-safe objects; the only Rust-side state is behind a Mutex.
unsafe impl Send for Device {}
// SAFETY: as above; all `&self` methods call thread-safe Embree functions.
unsafe impl Sync for Device {}

unsafe extern "C" fn record_error(user: *mut c_void, code: sys::RTCError, message: *const c_char) {
    if user.is_null() {
        return;
    }
    // SAFETY: `user` is the `ErrorSink` registered in `Device::new`, alive as long as the device.
    let sink = unsafe { &*(user as *const ErrorSink) };
    let text = if message.is_null() {
        String::new()
    } else {
        // SAFETY: Embree passes a NUL-terminated string valid for the duration of the call.
        unsafe { CStr::from_ptr(message) }
            .to_string_lossy()
            .into_owned()
    };
    if let Ok(mut slot) = sink.0.lock() {
        *slot = Some(format!("{} ({})", text, error_name(code)));
    }
}

fn error_name(code: sys::RTCError) -> &'static str {
    match code {
        sys::RTC_ERROR_NONE => "no error",
        sys::RTC_ERROR_INVALID_ARGUMENT => "invalid argument",
        sys::RTC_ERROR_INVALID_OPERATION => "invalid operation",
        sys::RTC_ERROR_OUT_OF_MEMORY => "out of memory",
        sys::RTC_ERROR_UNSUPPORTED_CPU => "unsupported CPU",
        sys::RTC_ERROR_CANCELLED => "cancelled",
        _ => "unknown error",
    }
}

impl Device {
    /// Creates a device with Embree's default configuration (the widest kernels the CPU runs).
    pub fn new() -> Result<Device, EmbreeError> {
        Device::with_config(&EmbreeConfig::default())
    }

    /// Creates a device with the configuration in `RAYTREE_EMBREE_CONFIG`, or the defaults
    /// when it is unset: what the test suite uses, so CI can run it under each kernel.
    pub fn from_env() -> Result<Device, EmbreeError> {
        Device::with_config(&EmbreeConfig::from_env()?)
    }

    /// Creates a device with `config` (`rtcNewDevice`'s string: `isa=avx2`, `threads=2`,
    /// `verbose=1`, ...). Embree's refusal is an error carrying Embree's own reason.
    pub fn with_config(config: &EmbreeConfig) -> Result<Device, EmbreeError> {
        let text = CString::new(config.text()).map_err(|_| EmbreeError::Config {
            config: config.text().replace('\0', "\\0"),
            message: "contains a NUL character".into(),
        })?;
        let ptr = if config.text().is_empty() {
            std::ptr::null()
        } else {
            text.as_ptr()
        };
        // SAFETY: `ptr` is NULL (Embree's defaults) or a NUL-terminated string that outlives
        // the call.
        let raw = unsafe { sys::rtcNewDevice(ptr) };
        if raw.is_null() {
            // SAFETY: rtcGetDeviceError(NULL) reports the error of the failed rtcNewDevice.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            let message = refusal(code, config);
            return Err(if config.text().is_empty() {
                EmbreeError::Device(message)
            } else {
                EmbreeError::Config {
                    config: config.text().to_string(),
                    message,
                }
            });
        }
        let sink = Box::new(ErrorSink(Mutex::new(None)));
        let user = &*sink as *const ErrorSink as *mut c_void;
        // SAFETY: `raw` is live; the callback and its user pointer outlive the device (the
        // sink is dropped after rtcReleaseDevice in Drop).
        unsafe { sys::rtcSetDeviceErrorFunction(raw, Some(record_error), user) };
        Ok(Device {
            raw,
            sink,
            config: config.clone(),
        })
    }

    /// The configuration the device was created with.
    pub fn config(&self) -> &EmbreeConfig {
        &self.config
    }

    pub(super) fn raw(&self) -> sys::RTCDevice {
        self.raw
    }

    /// Turns a pending Embree error into a Rust error naming what was being done.
    pub(super) fn check(&self, during: &str) -> Result<(), EmbreeError> {
        // SAFETY: the device is live.
        let code = unsafe { sys::rtcGetDeviceError(self.raw) };
        let recorded = self.sink.0.lock().ok().and_then(|mut s| s.take());
        if code == sys::RTC_ERROR_NONE && recorded.is_none() {
            return Ok(());
        }
        Err(EmbreeError::Operation {
            during: during.to_string(),
            message: recorded.unwrap_or_else(|| error_name(code).to_string()),
        })
    }

    /// The linked library's version, e.g. `3.13.5`.
    pub fn version(&self) -> String {
        // The property is an integer like 31305.
        let v = self.property(sys::RTC_DEVICE_PROPERTY_VERSION);
        format!("{}.{}.{}", v / 10000, (v / 100) % 100, v % 100)
    }

    /// Whether the library traces 8-wide packets natively (AVX) rather than emulating them.
    pub fn native_packets8(&self) -> bool {
        self.property(sys::RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED) != 0
    }

    /// The widest packet the device's kernels trace natively: 4 (SSE), 8 (AVX, AVX2) or 16
    /// (AVX-512), as Embree reports it.
    pub fn native_width(&self) -> u32 {
        if self.property(sys::RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0 {
            16
        } else if self.native_packets8() {
            8
        } else if self.property(sys::RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED) != 0 {
            4
        } else {
            1
        }
    }

    /// The kernel family Embree runs: the configuration's choice on this CPU
    /// ([`EmbreeConfig::expected_isa`]), narrowed to what Embree's native packet width says
    /// (a library built without some kernels runs the next narrower ones). The API cannot
    /// tell AVX from AVX2 apart; `verbose=1` in the configuration prints Embree's own list.
    pub fn kernels(&self) -> Isa {
        let expected = self.config.expected_isa().unwrap_or(Isa::Sse2);
        let width = self.native_width();
        if expected.native_width() <= width {
            expected
        } else if width >= 8 {
            expected.min(Isa::Avx2)
        } else {
            expected.min(Isa::Sse42)
        }
    }

    fn property(&self, prop: sys::RTCDeviceProperty) -> isize {
        // SAFETY: the device is live; reading a property has no other effect.
        unsafe { sys::rtcGetDeviceProperty(self.raw, prop) }
    }

    /// The API major version this binary was compiled against (3 or 4).
    pub fn api_major() -> u32 {
        if cfg!(embree_api = "4") {
            4
        } else {
            3
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: the device is live and released once; scenes hold their own references.
        unsafe { sys::rtcReleaseDevice(self.raw) };
    }
}

/// Why `rtcNewDevice` refused `config`: Embree's own message where the library keeps one
/// (Embree 4.3 and later), its error code's name, and for an unsupported instruction set what this CPU has.
fn refusal(code: sys::RTCError, config: &EmbreeConfig) -> String {
    #[cfg(embree_last_error_message)]
    let message = {
        // SAFETY: with a NULL device Embree returns the thread's last error message of a failed
        // rtcNewDevice (a static or thread-local string) or NULL.
        let p = unsafe { sys::rtcGetDeviceLastErrorMessage(std::ptr::null_mut()) };
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: a NUL-terminated string valid until the next Embree call on this thread.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    #[cfg(not(embree_last_error_message))]
    let message = String::new();
    let mut text = if message.is_empty() || message == "No error" {
        format!("Embree refused it ({}, error {code})", error_name(code))
    } else {
        format!(
            "Embree refused it: {message} ({}, error {code})",
            error_name(code)
        )
    };
    if code == sys::RTC_ERROR_UNSUPPORTED_CPU {
        if let Some(isa) = config.forced_isa() {
            text.push_str(&format!(
                "; this CPU runs Embree's kernels up to {}, not {isa}",
                Isa::of_cpu()
            ));
        }
    }
    text
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device")
            .field("version", &self.version())
            .field("config", &self.config.text())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_is_the_linked_major() {
        let d = Device::from_env().unwrap();
        let v = d.version();
        assert!(v.starts_with(&format!("{}.", Device::api_major())), "{v}");
        d.check("nothing").unwrap();
    }
}
