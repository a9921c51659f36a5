//! Embree scenes built from a [`Scene`], and the ray queries on them.
//!
//! Layout: a mesh placed once is baked into world space as top-level triangle geometries (one
//! per primitive), which traces fastest; a mesh placed several times (node re-use,
//! `EXT_mesh_gpu_instancing`) becomes one child scene, referenced by one Embree instance per
//! placement, so its triangles are stored once. `geom_map` turns Embree's ids back into the
//! scene's (instance, primitive, triangle).

use std::sync::Arc;

use glam::Mat4;

use super::device::{Device, EmbreeError};
use super::sys::{self, api};
use crate::accel::{Accelerator, BuildOptions, BuildQuality, Hit, LaneMask, Ray, Rays8};
use crate::scene::{Primitive, Scene};

/// What a top-level geometry id stands for.
#[derive(Debug, Clone, Copy)]
enum GeomRef {
    /// A baked primitive of one instance.
    Baked { instance: u32, primitive: u32 },
    /// An Embree instance; the hit's geomID (in the child scene) is the primitive index.
    Instance { instance: u32 },
    /// The identity instance of an animated scene's static part: the hit's geomID indexes
    /// `EmbreeScene::static_map`.
    Static,
}

/// An owned `RTCScene`.
struct RawScene(sys::RTCScene);

impl Drop for RawScene {
    fn drop(&mut self) {
        // SAFETY: the handle is live and released exactly once.
        unsafe { sys::rtcReleaseScene(self.0) };
    }
}

/// A committed Embree scene with the id map back to the [`Scene`].
pub struct EmbreeScene {
    top: RawScene,
    /// Child scenes of instanced meshes; kept alive while instances reference them.
    _children: Vec<RawScene>,
    /// The primitives' index buffers, which the geometries read in place
    /// (`rtcSetSharedGeometryBuffer`). Declared after the scenes, so dropped after them.
    _shared_indices: Vec<Arc<Vec<[u32; 3]>>>,
    geom_map: Vec<GeomRef>,
    /// Top-level geometry ids of the instances the posed animation moves.
    moving: Vec<u32>,
    /// For a posed scene, what each geometry of the static child scene is (its baked
    /// primitives): (instance, primitive).
    static_map: Vec<(u32, u32)>,
    device: Arc<Device>,
}

// SAFETY: a committed Embree scene may be queried from any number of threads at once (Embree's
// documented contract); the Rust-side data is immutable after construction.
unsafe impl Send for EmbreeScene {}
// SAFETY: as above.
unsafe impl Sync for EmbreeScene {}

fn quality(q: BuildQuality) -> sys::RTCBuildQuality {
    match q {
        BuildQuality::Low => sys::RTC_BUILD_QUALITY_LOW,
        BuildQuality::Medium => sys::RTC_BUILD_QUALITY_MEDIUM,
        BuildQuality::High => sys::RTC_BUILD_QUALITY_HIGH,
    }
}

fn to_u32(n: usize, what: &str) -> Result<u32, EmbreeError> {
    u32::try_from(n).map_err(|_| EmbreeError::TooLarge(format!("{n} {what}")))
}

impl EmbreeScene {
    /// Builds and commits the scene's BVH.
    ///
    /// A scene posed at a time of an animation ([`crate::scene::Instance::animated`]) is laid
    /// out for moving: what the animation moves is placed by Embree instances (even a mesh
    /// placed once), and everything baked goes into one child scene under an identity
    /// instance, so [`EmbreeScene::move_instances`] rebuilds only a top-level BVH of a few
    /// instances per frame. Every frame of the animation, in a sequence or alone, builds this
    /// layout, so each traces the same bits either way.
    pub fn build(
        device: Arc<Device>,
        scene: &Scene,
        options: BuildOptions,
    ) -> Result<EmbreeScene, EmbreeError> {
        let top = new_scene(&device, options)?;
        let posed = scene.instances.iter().any(|i| i.animated);
        // Where baked primitives go: the top level, or a posed scene's static child.
        let static_scene = if posed {
            Some(new_scene(&device, options)?)
        } else {
            None
        };
        let mut static_map = Vec::new();
        let mut shared = Vec::new();
        let mut moving_geoms = Vec::new();
        let mut children: Vec<Option<usize>> = vec![None; scene.meshes.len()];
        let mut child_scenes = Vec::new();
        let mut geom_map = Vec::new();
        let counts = scene.instance_counts();
        for (ii, inst) in scene.instances.iter().enumerate() {
            let instance = to_u32(ii, "instances")?;
            let mesh = &scene.meshes[inst.mesh];
            if counts[inst.mesh] <= 1 && !inst.animated {
                for (pi, prim) in mesh.primitives.iter().enumerate() {
                    let geom = triangle_geometry(
                        &device,
                        prim,
                        Some(&inst.transform),
                        options,
                        &mut shared,
                    )?;
                    let primitive = to_u32(pi, "primitives")?;
                    match &static_scene {
                        Some(child) => {
                            attach(&device, child, geom, static_map.len())?;
                            static_map.push((instance, primitive));
                        }
                        None => {
                            attach(&device, &top, geom, geom_map.len())?;
                            geom_map.push(GeomRef::Baked {
                                instance,
                                primitive,
                            });
                        }
                    }
                }
                continue;
            }
            let child = match children[inst.mesh] {
                Some(c) => c,
                None => {
                    let child = new_scene(&device, options)?;
                    for (pi, prim) in mesh.primitives.iter().enumerate() {
                        let geom = triangle_geometry(&device, prim, None, options, &mut shared)?;
                        attach(&device, &child, geom, pi)?;
                    }
                    // SAFETY: the scene is live; committing builds its BVH.
                    unsafe { sys::rtcCommitScene(child.0) };
                    device.check(&format!("building the BVH of mesh '{}'", mesh.name))?;
                    child_scenes.push(child);
                    children[inst.mesh] = Some(child_scenes.len() - 1);
                    child_scenes.len() - 1
                }
            };
            let geom = instance_geometry(&device, &child_scenes[child], &inst.transform)?;
            if inst.animated {
                moving_geoms.push(to_u32(geom_map.len(), "geometries")?);
            }
            attach(&device, &top, geom, geom_map.len())?;
            geom_map.push(GeomRef::Instance { instance });
        }
        if let Some(child) = static_scene {
            if !static_map.is_empty() {
                // SAFETY: the scene is live; committing builds its BVH.
                unsafe { sys::rtcCommitScene(child.0) };
                device.check("building the BVH of the scene's static part")?;
                let geom = instance_geometry(&device, &child, &Mat4::IDENTITY)?;
                attach(&device, &top, geom, geom_map.len())?;
                geom_map.push(GeomRef::Static);
            }
            child_scenes.push(child);
        }
        // SAFETY: the scene is live and every geometry attached to it is committed.
        unsafe { sys::rtcCommitScene(top.0) };
        device.check("building the top-level BVH")?;
        Ok(EmbreeScene {
            top,
            _children: child_scenes,
            _shared_indices: shared,
            geom_map,
            moving: moving_geoms,
            static_map,
            device,
        })
    }

    /// Re-places the instances the posed animation moves ([`EmbreeScene::build`]) at `scene`'s
    /// transforms (the same scene, posed at another time) and recommits: only the top-level
    /// BVH over the placements is rebuilt, from the same inputs a fresh build would take.
    pub fn move_instances(&mut self, scene: &Scene) -> Result<(), EmbreeError> {
        for &geom_id in &self.moving {
            let Some(GeomRef::Instance { instance }) = self.geom_map.get(geom_id as usize) else {
                continue;
            };
            let Some(inst) = scene.instances.get(*instance as usize) else {
                return Err(EmbreeError::Operation {
                    during: "moving instances".into(),
                    message: format!("the scene has no instance {instance}"),
                });
            };
            let xfm = embree_transform(&inst.transform);
            // SAFETY: the top scene is live and `geom_id` is one of its attached instance
            // geometries (it stays attached as long as the scene lives); Embree copies the
            // 12 floats and the geometry is recommitted before the scene.
            unsafe {
                let geom = sys::rtcGetGeometry(self.top.0, geom_id);
                sys::rtcSetGeometryTransform(
                    geom,
                    0,
                    sys::RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
                    xfm.as_ptr().cast(),
                );
                sys::rtcCommitGeometry(geom);
            }
            self.device.check("moving an instance")?;
        }
        // SAFETY: the scene is live and every geometry attached to it is committed.
        unsafe { sys::rtcCommitScene(self.top.0) };
        self.device.check("rebuilding the top-level BVH")
    }

    /// How many instances [`EmbreeScene::move_instances`] moves.
    pub fn moving_instances(&self) -> usize {
        self.moving.len()
    }

    /// The device the scene was built on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The device, shared: for building another scene on it.
    pub fn shared_device(&self) -> Arc<Device> {
        self.device.clone()
    }

    /// Number of top-level geometries (baked primitives plus instances).
    pub fn top_level_geometries(&self) -> usize {
        self.geom_map.len()
    }

    /// Maps Embree's ids of a hit back to the scene's.
    #[inline]
    fn resolve(&self, geom_id: u32, inst_id: u32, prim_id: u32) -> Option<(u32, u32, u32)> {
        if inst_id != sys::RTC_INVALID_GEOMETRY_ID {
            match self.geom_map.get(inst_id as usize)? {
                GeomRef::Instance { instance } => Some((*instance, geom_id, prim_id)),
                GeomRef::Static => {
                    let &(instance, primitive) = self.static_map.get(geom_id as usize)?;
                    Some((instance, primitive, prim_id))
                }
                GeomRef::Baked { .. } => None,
            }
        } else {
            match self.geom_map.get(geom_id as usize)? {
                GeomRef::Baked {
                    instance,
                    primitive,
                } => Some((*instance, *primitive, prim_id)),
                GeomRef::Instance { .. } | GeomRef::Static => None,
            }
        }
    }
}

fn new_scene(device: &Device, options: BuildOptions) -> Result<RawScene, EmbreeError> {
    // SAFETY: the device is live.
    let raw = unsafe { sys::rtcNewScene(device.raw()) };
    device.check("creating a scene")?;
    if raw.is_null() {
        return Err(EmbreeError::Operation {
            during: "creating a scene".into(),
            message: "rtcNewScene returned NULL".into(),
        });
    }
    let scene = RawScene(raw);
    let mut flags = sys::RTC_SCENE_FLAG_NONE;
    if options.robust {
        flags |= sys::RTC_SCENE_FLAG_ROBUST;
    }
    if options.compact {
        flags |= sys::RTC_SCENE_FLAG_COMPACT;
    }
    // SAFETY: the scene is live; flags and quality are valid enum values.
    unsafe {
        sys::rtcSetSceneFlags(scene.0, flags);
        sys::rtcSetSceneBuildQuality(scene.0, quality(options.quality));
    }
    device.check("configuring a scene")?;
    Ok(scene)
}

/// An owned, not yet attached `RTCGeometry`.
struct RawGeometry(sys::RTCGeometry);

impl Drop for RawGeometry {
    fn drop(&mut self) {
        // SAFETY: live handle released once; a scene it is attached to keeps its own reference.
        unsafe { sys::rtcReleaseGeometry(self.0) };
    }
}

fn new_geometry(device: &Device, kind: sys::RTCGeometryType) -> Result<RawGeometry, EmbreeError> {
    // SAFETY: the device is live; kind is a valid geometry type.
    let raw = unsafe { sys::rtcNewGeometry(device.raw(), kind) };
    device.check("creating a geometry")?;
    if raw.is_null() {
        return Err(EmbreeError::Operation {
            during: "creating a geometry".into(),
            message: "rtcNewGeometry returned NULL".into(),
        });
    }
    Ok(RawGeometry(raw))
}

/// A triangle geometry: its vertices (optionally transformed) in an Embree-owned buffer (padded
/// for Embree's 16-byte loads), its indices read where the primitive holds them — `shared`
/// keeps a reference to them for as long as the Embree scene lives.
fn triangle_geometry(
    device: &Device,
    prim: &Primitive,
    transform: Option<&Mat4>,
    options: BuildOptions,
    shared: &mut Vec<Arc<Vec<[u32; 3]>>>,
) -> Result<RawGeometry, EmbreeError> {
    let geom = new_geometry(device, sys::RTC_GEOMETRY_TYPE_TRIANGLE)?;
    let nv = prim.positions.len();
    let nt = prim.triangles.len();
    // SAFETY: live geometry; Embree allocates nv float3 items (with the padding it needs for
    // vector loads) and returns a pointer to them, or NULL with an error set.
    let vptr = unsafe {
        sys::rtcSetNewGeometryBuffer(
            geom.0,
            sys::RTC_BUFFER_TYPE_VERTEX,
            0,
            sys::RTC_FORMAT_FLOAT3,
            12,
            nv,
        )
    } as *mut [f32; 3];
    device.check("allocating a vertex buffer")?;
    if vptr.is_null() {
        return Err(EmbreeError::Operation {
            during: "allocating a vertex buffer".into(),
            message: "rtcSetNewGeometryBuffer returned NULL".into(),
        });
    }
    // SAFETY: Embree returned a buffer of exactly nv 12-byte items, 4-byte aligned, owned by
    // the geometry and not yet read by Embree.
    let verts = unsafe { std::slice::from_raw_parts_mut(vptr, nv) };
    for (dst, p) in verts.iter_mut().zip(&prim.positions) {
        let w = transform.map_or(*p, |m| m.transform_point3(*p));
        *dst = w.to_array();
    }
    // The indices are shared, not copied (index buffers need no padding; only vertex buffers
    // are read with 16-byte loads).
    let triangles = Arc::clone(&prim.triangles);
    // SAFETY: live geometry; `triangles` is nt contiguous [u32; 3] items (12-byte stride,
    // 4-byte aligned), immutable while any clone of the `Arc` lives, and `shared` — moved into
    // the `EmbreeScene` that owns this geometry — keeps a clone until the scene is released.
    unsafe {
        sys::rtcSetSharedGeometryBuffer(
            geom.0,
            sys::RTC_BUFFER_TYPE_INDEX,
            0,
            sys::RTC_FORMAT_UINT3,
            triangles.as_ptr().cast(),
            0,
            12,
            nt,
        )
    };
    device.check("sharing an index buffer")?;
    shared.push(triangles);
    // SAFETY: live geometry with both buffers set.
    unsafe {
        sys::rtcSetGeometryBuildQuality(geom.0, quality(options.quality));
        sys::rtcCommitGeometry(geom.0);
    }
    device.check("committing a triangle geometry")?;
    Ok(geom)
}

/// `transform` as Embree's column-major 3×4: the first three rows of each of the four
/// columns.
fn embree_transform(transform: &Mat4) -> [f32; 12] {
    let c = transform.to_cols_array_2d();
    [
        c[0][0], c[0][1], c[0][2], c[1][0], c[1][1], c[1][2], c[2][0], c[2][1], c[2][2], c[3][0],
        c[3][1], c[3][2],
    ]
}

fn instance_geometry(
    device: &Device,
    child: &RawScene,
    transform: &Mat4,
) -> Result<RawGeometry, EmbreeError> {
    let geom = new_geometry(device, sys::RTC_GEOMETRY_TYPE_INSTANCE)?;
    let xfm = embree_transform(transform);
    // SAFETY: live geometry and committed child scene; Embree copies the 12 floats.
    unsafe {
        sys::rtcSetGeometryInstancedScene(geom.0, child.0);
        sys::rtcSetGeometryTransform(
            geom.0,
            0,
            sys::RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
            xfm.as_ptr().cast(),
        );
        sys::rtcCommitGeometry(geom.0);
    }
    device.check("committing an instance")?;
    Ok(geom)
}

fn attach(
    device: &Device,
    scene: &RawScene,
    geom: RawGeometry,
    expected_id: usize,
) -> Result<(), EmbreeError> {
    // SAFETY: live scene and committed geometry; the scene takes its own reference, and ours is
    // released when `geom` drops.
    let id = unsafe { sys::rtcAttachGeometry(scene.0, geom.0) };
    device.check("attaching a geometry")?;
    // Ids are assigned in order on a fresh scene; the id map relies on it.
    if id as usize != expected_id {
        return Err(EmbreeError::Operation {
            during: "attaching a geometry".into(),
            message: format!("expected geometry id {expected_id}, Embree gave {id}"),
        });
    }
    Ok(())
}

#[inline]
fn rtc_ray(ray: &Ray) -> sys::RTCRay {
    sys::RTCRay {
        org_x: ray.origin.x,
        org_y: ray.origin.y,
        org_z: ray.origin.z,
        tnear: ray.tmin,
        dir_x: ray.dir.x,
        dir_y: ray.dir.y,
        dir_z: ray.dir.z,
        time: 0.0,
        tfar: ray.tmax,
        // Masks are compiled into Debian's build: all bits on, or rays miss everything.
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

/// The valid mask of an 8-wide query over lanes `active`.
#[inline]
fn valid8(active: LaneMask) -> api::ValidMask8 {
    api::ValidMask8(std::array::from_fn(|i| {
        if active & (1 << i) != 0 {
            -1
        } else {
            0
        }
    }))
}

/// Writes `rays` into Embree's 8-wide packet `out`, array by array: built whole and moved
/// into place, the packet was copied through two `memcpy` calls per query (callgrind).
#[inline]
fn fill_ray8(out: &mut sys::RTCRay8, rays: &Rays8) {
    out.org_x = rays.origin[0];
    out.org_y = rays.origin[1];
    out.org_z = rays.origin[2];
    out.tnear = rays.tmin;
    out.dir_x = rays.dir[0];
    out.dir_y = rays.dir[1];
    out.dir_z = rays.dir[2];
    out.tfar = rays.tmax;
    // Masks are compiled into Debian's build: all bits on, or rays miss everything.
    out.mask = [u32::MAX; 8];
}

impl Accelerator for EmbreeScene {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut rh = sys::RTCRayHit {
            ray: rtc_ray(ray),
            hit: sys::RTCHit {
                geomID: sys::RTC_INVALID_GEOMETRY_ID,
                instID: [sys::RTC_INVALID_GEOMETRY_ID],
                ..Default::default()
            },
        };
        // SAFETY: the top scene is committed and alive as long as self.
        unsafe { api::intersect1(self.top.0, &mut rh) };
        if rh.hit.geomID == sys::RTC_INVALID_GEOMETRY_ID {
            return None;
        }
        let (instance, primitive, triangle) =
            self.resolve(rh.hit.geomID, rh.hit.instID[0], rh.hit.primID)?;
        Some(Hit {
            t: rh.ray.tfar,
            u: rh.hit.u,
            v: rh.hit.v,
            instance,
            primitive,
            triangle,
        })
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        let mut r = rtc_ray(ray);
        // SAFETY: as for intersect.
        unsafe { api::occluded1(self.top.0, &mut r) };
        r.tfar == f32::NEG_INFINITY
    }

    fn intersect8(&self, rays: &[Ray; 8], active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        self.intersect8_soa(&Rays8::from_rays(rays), active, hits);
    }

    fn intersect8_soa(&self, rays: &Rays8, active: LaneMask, hits: &mut [Option<Hit>; 8]) {
        let valid = valid8(active);
        let mut rh = sys::RTCRayHit8::default();
        fill_ray8(&mut rh.ray, rays);
        rh.hit.geomID = [sys::RTC_INVALID_GEOMETRY_ID; 8];
        rh.hit.instID = [[sys::RTC_INVALID_GEOMETRY_ID; 8]];
        // SAFETY: committed scene; the packet and mask are 32-byte aligned by their types.
        unsafe { api::intersect8(&valid, self.top.0, &mut rh, true) };
        if rh.hit.geomID == [sys::RTC_INVALID_GEOMETRY_ID; 8] {
            // Nothing hit (most packets of a frame with sky around the object).
            *hits = [None; 8];
            return;
        }
        for (i, out) in hits.iter_mut().enumerate() {
            let g = rh.hit.geomID[i];
            *out = if active & (1 << i) == 0 || g == sys::RTC_INVALID_GEOMETRY_ID {
                None
            } else {
                self.resolve(g, rh.hit.instID[0][i], rh.hit.primID[i]).map(
                    |(instance, primitive, triangle)| Hit {
                        t: rh.ray.tfar[i],
                        u: rh.hit.u[i],
                        v: rh.hit.v[i],
                        instance,
                        primitive,
                        triangle,
                    },
                )
            };
        }
    }

    fn occluded8(&self, rays: &[Ray; 8], active: LaneMask) -> LaneMask {
        self.occluded8_soa(&Rays8::from_rays(rays), active)
    }

    fn occluded8_soa(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.occluded8_packet(rays, active, true)
    }

    /// Embree 3's coherent traversal follows a packet's rays as one frustum: fast for a
    /// camera's or a light's packet, slow for rays that fan out from one point (the sky's
    /// shadow rays of a hit), which take its incoherent (hybrid) traversal.
    fn occluded8_scattered(&self, rays: &Rays8, active: LaneMask) -> LaneMask {
        self.occluded8_packet(rays, active, false)
    }
}

impl EmbreeScene {
    /// Occlusion of the active lanes of `rays`, with Embree's coherent or incoherent
    /// traversal.
    fn occluded8_packet(&self, rays: &Rays8, active: LaneMask, coherent: bool) -> LaneMask {
        let valid = valid8(active);
        let mut ray = sys::RTCRay8::default();
        fill_ray8(&mut ray, rays);
        // SAFETY: as for intersect8.
        unsafe { api::occluded8(&valid, self.top.0, &mut ray, coherent) };
        let mut out = 0;
        for i in 0..8 {
            if active & (1 << i) != 0 && ray.tfar[i] == f32::NEG_INFINITY {
                out |= 1 << i;
            }
        }
        out
    }
}
