//! Hand-written bindings to the parts of Embree's C API that raytree uses, for Embree 3 and 4.
//!
//! Struct layouts follow `rtcore_ray.h` for `RTC_MAX_INSTANCE_LEVEL_COUNT == 1` (build.rs refuses
//! other values). The one layout difference between the versions, Embree 4.3+'s `instPrimID` in
//! `RTCHit`, is behind `cfg(embree_inst_prim_id)`. The calls whose signatures differ between the
//! versions live in [`api`], the only place that knows which version is linked.
#![allow(non_camel_case_types, non_snake_case, dead_code)]

use std::ffi::{c_char, c_int, c_uint, c_void};

/// Opaque handle types.
pub type RTCDevice = *mut c_void;
pub type RTCScene = *mut c_void;
pub type RTCGeometry = *mut c_void;

pub const RTC_INVALID_GEOMETRY_ID: c_uint = u32::MAX;

pub type RTCError = c_int;
pub const RTC_ERROR_NONE: RTCError = 0;
pub const RTC_ERROR_UNKNOWN: RTCError = 1;
pub const RTC_ERROR_INVALID_ARGUMENT: RTCError = 2;
pub const RTC_ERROR_INVALID_OPERATION: RTCError = 3;
pub const RTC_ERROR_OUT_OF_MEMORY: RTCError = 4;
pub const RTC_ERROR_UNSUPPORTED_CPU: RTCError = 5;
pub const RTC_ERROR_CANCELLED: RTCError = 6;

pub type RTCDeviceProperty = c_int;
pub const RTC_DEVICE_PROPERTY_VERSION: RTCDeviceProperty = 0;
pub const RTC_DEVICE_PROPERTY_NATIVE_RAY4_SUPPORTED: RTCDeviceProperty = 32;
pub const RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED: RTCDeviceProperty = 33;
pub const RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED: RTCDeviceProperty = 34;

pub type RTCGeometryType = c_int;
pub const RTC_GEOMETRY_TYPE_TRIANGLE: RTCGeometryType = 0;
pub const RTC_GEOMETRY_TYPE_INSTANCE: RTCGeometryType = 121;

pub type RTCBufferType = c_int;
pub const RTC_BUFFER_TYPE_INDEX: RTCBufferType = 0;
pub const RTC_BUFFER_TYPE_VERTEX: RTCBufferType = 1;

pub type RTCFormat = c_int;
pub const RTC_FORMAT_UINT3: RTCFormat = 0x5003;
pub const RTC_FORMAT_FLOAT3: RTCFormat = 0x9003;
pub const RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR: RTCFormat = 0x9234;

pub type RTCBuildQuality = c_int;
pub const RTC_BUILD_QUALITY_LOW: RTCBuildQuality = 0;
pub const RTC_BUILD_QUALITY_MEDIUM: RTCBuildQuality = 1;
pub const RTC_BUILD_QUALITY_HIGH: RTCBuildQuality = 2;

pub type RTCSceneFlags = c_int;
pub const RTC_SCENE_FLAG_NONE: RTCSceneFlags = 0;
pub const RTC_SCENE_FLAG_COMPACT: RTCSceneFlags = 1 << 1;
pub const RTC_SCENE_FLAG_ROBUST: RTCSceneFlags = 1 << 2;

pub type RTCErrorFunction =
    Option<unsafe extern "C" fn(user_ptr: *mut c_void, code: RTCError, message: *const c_char)>;

/// `struct RTCRay`: a single ray (48 bytes, 16-byte aligned).
#[repr(C, align(16))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCRay {
    pub org_x: f32,
    pub org_y: f32,
    pub org_z: f32,
    pub tnear: f32,
    pub dir_x: f32,
    pub dir_y: f32,
    pub dir_z: f32,
    pub time: f32,
    pub tfar: f32,
    pub mask: c_uint,
    pub id: c_uint,
    pub flags: c_uint,
}

/// `struct RTCHit`: the hit record of a single ray (32 bytes; 48 with `instPrimID`).
#[repr(C, align(16))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCHit {
    pub Ng_x: f32,
    pub Ng_y: f32,
    pub Ng_z: f32,
    pub u: f32,
    pub v: f32,
    pub primID: c_uint,
    pub geomID: c_uint,
    pub instID: [c_uint; 1],
    #[cfg(embree_inst_prim_id)]
    pub instPrimID: [c_uint; 1],
}

/// `struct RTCRayHit`.
#[repr(C, align(16))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCRayHit {
    pub ray: RTCRay,
    pub hit: RTCHit,
}

/// `struct RTCRay8`: eight rays, structure of arrays (384 bytes, 32-byte aligned).
#[repr(C, align(32))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCRay8 {
    pub org_x: [f32; 8],
    pub org_y: [f32; 8],
    pub org_z: [f32; 8],
    pub tnear: [f32; 8],
    pub dir_x: [f32; 8],
    pub dir_y: [f32; 8],
    pub dir_z: [f32; 8],
    pub time: [f32; 8],
    pub tfar: [f32; 8],
    pub mask: [c_uint; 8],
    pub id: [c_uint; 8],
    pub flags: [c_uint; 8],
}

/// `struct RTCHit8`.
#[repr(C, align(32))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCHit8 {
    pub Ng_x: [f32; 8],
    pub Ng_y: [f32; 8],
    pub Ng_z: [f32; 8],
    pub u: [f32; 8],
    pub v: [f32; 8],
    pub primID: [c_uint; 8],
    pub geomID: [c_uint; 8],
    pub instID: [[c_uint; 8]; 1],
    #[cfg(embree_inst_prim_id)]
    pub instPrimID: [[c_uint; 8]; 1],
}

/// `struct RTCRayHit8`.
#[repr(C, align(32))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCRayHit8 {
    pub ray: RTCRay8,
    pub hit: RTCHit8,
}

/// `struct RTCBounds`.
#[repr(C, align(16))]
#[derive(Debug, Clone, Copy, Default)]
pub struct RTCBounds {
    pub lower_x: f32,
    pub lower_y: f32,
    pub lower_z: f32,
    pub align0: f32,
    pub upper_x: f32,
    pub upper_y: f32,
    pub upper_z: f32,
    pub align1: f32,
}

extern "C" {
    pub fn rtcNewDevice(config: *const c_char) -> RTCDevice;
    pub fn rtcReleaseDevice(device: RTCDevice);
    pub fn rtcGetDeviceProperty(device: RTCDevice, prop: RTCDeviceProperty) -> isize;
    pub fn rtcGetDeviceError(device: RTCDevice) -> RTCError;
    /// Embree 4.3+: the message of the last error (of the thread's failed `rtcNewDevice` when
    /// `device` is NULL). Embree 3 and 4.0–4.2 have no such call (build.rs checks the library).
    #[cfg(embree_last_error_message)]
    pub fn rtcGetDeviceLastErrorMessage(device: RTCDevice) -> *const c_char;
    pub fn rtcSetDeviceErrorFunction(
        device: RTCDevice,
        error: RTCErrorFunction,
        user_ptr: *mut c_void,
    );

    pub fn rtcNewScene(device: RTCDevice) -> RTCScene;
    pub fn rtcReleaseScene(scene: RTCScene);
    pub fn rtcAttachGeometry(scene: RTCScene, geometry: RTCGeometry) -> c_uint;
    pub fn rtcCommitScene(scene: RTCScene);
    pub fn rtcSetSceneBuildQuality(scene: RTCScene, quality: RTCBuildQuality);
    pub fn rtcSetSceneFlags(scene: RTCScene, flags: RTCSceneFlags);
    pub fn rtcGetSceneBounds(scene: RTCScene, bounds: *mut RTCBounds);
    /// The geometry attached as `geom_id` (no reference taken: valid while attached).
    pub fn rtcGetGeometry(scene: RTCScene, geom_id: c_uint) -> RTCGeometry;

    pub fn rtcNewGeometry(device: RTCDevice, kind: RTCGeometryType) -> RTCGeometry;
    pub fn rtcReleaseGeometry(geometry: RTCGeometry);
    pub fn rtcCommitGeometry(geometry: RTCGeometry);
    pub fn rtcSetGeometryBuildQuality(geometry: RTCGeometry, quality: RTCBuildQuality);
    pub fn rtcSetNewGeometryBuffer(
        geometry: RTCGeometry,
        kind: RTCBufferType,
        slot: c_uint,
        format: RTCFormat,
        byte_stride: usize,
        item_count: usize,
    ) -> *mut c_void;
    pub fn rtcSetSharedGeometryBuffer(
        geometry: RTCGeometry,
        kind: RTCBufferType,
        slot: c_uint,
        format: RTCFormat,
        ptr: *const c_void,
        byte_offset: usize,
        byte_stride: usize,
        item_count: usize,
    );
    pub fn rtcSetGeometryInstancedScene(geometry: RTCGeometry, scene: RTCScene);
    pub fn rtcSetGeometryTransform(
        geometry: RTCGeometry,
        time_step: c_uint,
        format: RTCFormat,
        xfm: *const c_void,
    );
}

/// The ray-query calls, whose signatures differ between Embree 3 and 4. Everything else in the
/// crate calls these four wrappers and never sees the difference.
pub mod api {
    use super::*;

    /// Embree 3's `struct RTCIntersectContext` (24 bytes; 28+ with `EMBREE_MIN_WIDTH`).
    #[cfg(embree_api = "3")]
    #[repr(C)]
    #[derive(Debug, Clone, Copy)]
    pub struct RTCIntersectContext {
        pub flags: c_uint,
        pub filter: *const c_void,
        pub instID: [c_uint; 1],
        #[cfg(embree_min_width)]
        pub minWidthDistanceFactor: f32,
    }

    /// Embree 3's `RTC_INTERSECT_CONTEXT_FLAG_COHERENT`.
    #[cfg(embree_api = "3")]
    pub const RTC_INTERSECT_CONTEXT_FLAG_COHERENT: c_uint = 1;

    /// What `rtcInitIntersectContext` (an inline function in the header) does.
    #[cfg(embree_api = "3")]
    fn context(coherent: bool) -> RTCIntersectContext {
        RTCIntersectContext {
            flags: if coherent {
                RTC_INTERSECT_CONTEXT_FLAG_COHERENT
            } else {
                0
            },
            filter: std::ptr::null(),
            instID: [RTC_INVALID_GEOMETRY_ID],
            #[cfg(embree_min_width)]
            minWidthDistanceFactor: 0.0,
        }
    }

    #[cfg(embree_api = "3")]
    extern "C" {
        fn rtcIntersect1(scene: RTCScene, ctx: *mut RTCIntersectContext, rayhit: *mut RTCRayHit);
        fn rtcOccluded1(scene: RTCScene, ctx: *mut RTCIntersectContext, ray: *mut RTCRay);
        fn rtcIntersect8(
            valid: *const c_int,
            scene: RTCScene,
            ctx: *mut RTCIntersectContext,
            rayhit: *mut RTCRayHit8,
        );
        fn rtcOccluded8(
            valid: *const c_int,
            scene: RTCScene,
            ctx: *mut RTCIntersectContext,
            ray: *mut RTCRay8,
        );
    }

    #[cfg(embree_api = "4")]
    extern "C" {
        // The last argument is `RTCIntersectArguments*` / `RTCOccludedArguments*`; raytree
        // always passes NULL (Embree's defaults), so the structs need no Rust declaration.
        fn rtcIntersect1(scene: RTCScene, rayhit: *mut RTCRayHit, args: *mut c_void);
        fn rtcOccluded1(scene: RTCScene, ray: *mut RTCRay, args: *mut c_void);
        fn rtcIntersect8(
            valid: *const c_int,
            scene: RTCScene,
            rayhit: *mut RTCRayHit8,
            args: *mut c_void,
        );
        fn rtcOccluded8(valid: *const c_int, scene: RTCScene, ray: *mut RTCRay8, args: *mut c_void);
    }

    /// Closest hit of one ray.
    ///
    /// # Safety
    /// `scene` must be a committed, live scene.
    #[inline]
    pub unsafe fn intersect1(scene: RTCScene, rayhit: &mut RTCRayHit) {
        #[cfg(embree_api = "3")]
        {
            let mut ctx = context(false);
            // SAFETY: the caller guarantees the scene; ctx and rayhit are valid for the call.
            unsafe { rtcIntersect1(scene, &mut ctx, rayhit) }
        }
        #[cfg(embree_api = "4")]
        // SAFETY: the caller guarantees the scene; rayhit is valid; NULL selects defaults.
        unsafe {
            rtcIntersect1(scene, rayhit, std::ptr::null_mut())
        }
    }

    /// Any hit of one ray: sets `ray.tfar` to −∞ when occluded.
    ///
    /// # Safety
    /// `scene` must be a committed, live scene.
    #[inline]
    pub unsafe fn occluded1(scene: RTCScene, ray: &mut RTCRay) {
        #[cfg(embree_api = "3")]
        {
            let mut ctx = context(false);
            // SAFETY: as for intersect1.
            unsafe { rtcOccluded1(scene, &mut ctx, ray) }
        }
        #[cfg(embree_api = "4")]
        // SAFETY: as for intersect1.
        unsafe {
            rtcOccluded1(scene, ray, std::ptr::null_mut())
        }
    }

    /// Closest hits of an 8-wide packet; `valid[i] == -1` marks the active lanes.
    ///
    /// # Safety
    /// `scene` must be a committed, live scene; `valid` is 32-byte aligned (guaranteed by
    /// [`ValidMask8`]).
    #[inline]
    pub unsafe fn intersect8(
        valid: &ValidMask8,
        scene: RTCScene,
        rayhit: &mut RTCRayHit8,
        coherent: bool,
    ) {
        #[cfg(embree_api = "3")]
        {
            let mut ctx = context(coherent);
            // SAFETY: aligned valid mask and packet, live scene.
            unsafe { rtcIntersect8(valid.0.as_ptr(), scene, &mut ctx, rayhit) }
        }
        #[cfg(embree_api = "4")]
        {
            let _ = coherent;
            // SAFETY: aligned valid mask and packet, live scene.
            unsafe { rtcIntersect8(valid.0.as_ptr(), scene, rayhit, std::ptr::null_mut()) }
        }
    }

    /// Occlusion of an 8-wide packet: occluded lanes get `tfar = −∞`.
    ///
    /// # Safety
    /// As for [`intersect8`].
    #[inline]
    pub unsafe fn occluded8(
        valid: &ValidMask8,
        scene: RTCScene,
        ray: &mut RTCRay8,
        coherent: bool,
    ) {
        #[cfg(embree_api = "3")]
        {
            let mut ctx = context(coherent);
            // SAFETY: aligned valid mask and packet, live scene.
            unsafe { rtcOccluded8(valid.0.as_ptr(), scene, &mut ctx, ray) }
        }
        #[cfg(embree_api = "4")]
        {
            let _ = coherent;
            // SAFETY: aligned valid mask and packet, live scene.
            unsafe { rtcOccluded8(valid.0.as_ptr(), scene, ray, std::ptr::null_mut()) }
        }
    }

    /// The valid-lane mask of an 8-wide query; Embree reads it with aligned vector loads.
    #[repr(C, align(32))]
    #[derive(Debug, Clone, Copy)]
    pub struct ValidMask8(pub [c_int; 8]);
}

#[cfg(test)]
mod layout_tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_match_the_documented_sizes() {
        assert_eq!(size_of::<RTCRay>(), 48);
        assert_eq!(offset_of!(RTCRay, tfar), 32);
        assert_eq!(offset_of!(RTCRayHit, hit), 48);
        #[cfg(not(embree_inst_prim_id))]
        {
            assert_eq!(size_of::<RTCHit>(), 32);
            assert_eq!(size_of::<RTCRayHit>(), 80);
            assert_eq!(size_of::<RTCRayHit8>(), 640);
        }
        #[cfg(embree_inst_prim_id)]
        {
            assert_eq!(size_of::<RTCHit>(), 48);
            assert_eq!(size_of::<RTCRayHit>(), 96);
        }
        assert_eq!(align_of::<RTCRayHit8>(), 32);
        assert_eq!(size_of::<RTCRay8>(), 384);
        assert_eq!(align_of::<api::ValidMask8>(), 32);
        #[cfg(all(embree_api = "3", not(embree_min_width)))]
        assert_eq!(size_of::<api::RTCIntersectContext>(), 24);
    }

    /// The constants the C compiler computed from the installed header (build.rs).
    #[cfg(embree_header_layout)]
    #[allow(non_upper_case_globals, dead_code)]
    mod header {
        include!(concat!(env!("OUT_DIR"), "/embree_header_layout.rs"));
    }

    #[test]
    #[cfg(embree_header_layout)]
    fn layouts_match_the_installed_header() {
        use header::*;
        assert_eq!(size_of::<RTCRay>(), SIZEOF_RTCRay);
        assert_eq!(align_of::<RTCRay>(), ALIGNOF_RTCRay);
        assert_eq!(size_of::<RTCHit>(), SIZEOF_RTCHit);
        assert_eq!(align_of::<RTCHit>(), ALIGNOF_RTCHit);
        assert_eq!(size_of::<RTCRayHit>(), SIZEOF_RTCRayHit);
        assert_eq!(size_of::<RTCRay8>(), SIZEOF_RTCRay8);
        assert_eq!(align_of::<RTCRay8>(), ALIGNOF_RTCRay8);
        assert_eq!(size_of::<RTCHit8>(), SIZEOF_RTCHit8);
        assert_eq!(size_of::<RTCRayHit8>(), SIZEOF_RTCRayHit8);
        assert_eq!(align_of::<RTCRayHit8>(), ALIGNOF_RTCRayHit8);
        assert_eq!(size_of::<RTCBounds>(), SIZEOF_RTCBounds);
        assert_eq!(offset_of!(RTCRay, org_x), OFFSETOF_RTCRay_org_x);
        assert_eq!(offset_of!(RTCRay, tnear), OFFSETOF_RTCRay_tnear);
        assert_eq!(offset_of!(RTCRay, dir_x), OFFSETOF_RTCRay_dir_x);
        assert_eq!(offset_of!(RTCRay, time), OFFSETOF_RTCRay_time);
        assert_eq!(offset_of!(RTCRay, tfar), OFFSETOF_RTCRay_tfar);
        assert_eq!(offset_of!(RTCRay, mask), OFFSETOF_RTCRay_mask);
        assert_eq!(offset_of!(RTCRay, id), OFFSETOF_RTCRay_id);
        assert_eq!(offset_of!(RTCRay, flags), OFFSETOF_RTCRay_flags);
        assert_eq!(offset_of!(RTCHit, Ng_x), OFFSETOF_RTCHit_Ng_x);
        assert_eq!(offset_of!(RTCHit, u), OFFSETOF_RTCHit_u);
        assert_eq!(offset_of!(RTCHit, v), OFFSETOF_RTCHit_v);
        assert_eq!(offset_of!(RTCHit, primID), OFFSETOF_RTCHit_primID);
        assert_eq!(offset_of!(RTCHit, geomID), OFFSETOF_RTCHit_geomID);
        assert_eq!(offset_of!(RTCHit, instID), OFFSETOF_RTCHit_instID);
        assert_eq!(offset_of!(RTCRayHit, hit), OFFSETOF_RTCRayHit_hit);
        assert_eq!(offset_of!(RTCRayHit8, hit), OFFSETOF_RTCRayHit8_hit);
        assert_eq!(offset_of!(RTCHit8, geomID), OFFSETOF_RTCHit8_geomID);
        assert_eq!(offset_of!(RTCHit8, instID), OFFSETOF_RTCHit8_instID);
        assert_eq!(RTC_SCENE_FLAG_COMPACT, VALUE_RTC_SCENE_FLAG_COMPACT);
        assert_eq!(RTC_SCENE_FLAG_ROBUST, VALUE_RTC_SCENE_FLAG_ROBUST);
        #[cfg(embree_api = "3")]
        {
            assert_eq!(
                size_of::<api::RTCIntersectContext>(),
                SIZEOF_RTCIntersectContext
            );
            assert_eq!(
                offset_of!(api::RTCIntersectContext, filter),
                OFFSETOF_RTCIntersectContext_filter
            );
            assert_eq!(
                offset_of!(api::RTCIntersectContext, instID),
                OFFSETOF_RTCIntersectContext_instID
            );
        }
    }
}
