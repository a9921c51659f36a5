//! The Embree device: created once, shared by every scene, and the channel through which Embree
//! reports errors. Errors are never silent: the error callback records Embree's message and
//! every fallible operation checks `rtcGetDeviceError` afterwards.

use std::ffi::{c_char, c_void, CStr};
use std::sync::Mutex;

use super::sys;

/// An error reported by Embree.
#[derive(Debug, thiserror::Error)]
pub enum EmbreeError {
    /// `rtcNewDevice` failed (unsupported CPU, bad configuration, ...).
    #[error("Embree could not create a device: {0}")]
    Device(String),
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
    /// Creates a device with Embree's default configuration.
    pub fn new() -> Result<Device, EmbreeError> {
        // SAFETY: a NULL config string selects the defaults.
        let raw = unsafe { sys::rtcNewDevice(std::ptr::null()) };
        if raw.is_null() {
            // SAFETY: rtcGetDeviceError(NULL) reports the error of the failed rtcNewDevice.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError::Device(error_name(code).to_string()));
        }
        let sink = Box::new(ErrorSink(Mutex::new(None)));
        let user = &*sink as *const ErrorSink as *mut c_void;
        // SAFETY: `raw` is live; the callback and its user pointer outlive the device (the
        // sink is dropped after rtcReleaseDevice in Drop).
        unsafe { sys::rtcSetDeviceErrorFunction(raw, Some(record_error), user) };
        Ok(Device { raw, sink })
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
        // SAFETY: the device is live; the property is an integer like 31305.
        let v = unsafe { sys::rtcGetDeviceProperty(self.raw, sys::RTC_DEVICE_PROPERTY_VERSION) };
        format!("{}.{}.{}", v / 10000, (v / 100) % 100, v % 100)
    }

    /// Whether the library traces 8-wide packets natively (AVX) rather than emulating them.
    pub fn native_packets8(&self) -> bool {
        // SAFETY: the device is live.
        unsafe {
            sys::rtcGetDeviceProperty(self.raw, sys::RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED) != 0
        }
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

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device")
            .field("version", &self.version())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_is_the_linked_major() {
        let d = Device::new().unwrap();
        let v = d.version();
        assert!(v.starts_with(&format!("{}.", Device::api_major())), "{v}");
        d.check("nothing").unwrap();
    }
}
